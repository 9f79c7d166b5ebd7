#include "expect_error.h"
#include "op_test.h"
#include "ops/loss.h"
#include "ref/loss.h"

namespace coamd::test {
namespace {

using ops::Regression;

// The loss is one float summed in two float stages of up to ~1000 terms each: relative error up
// to ~1e-6, so the squared error (the NMSE of one value) up to ~1e-12; the bound leaves 100x.
// The gradient is elementwise (one rounding per factor, NMSE ~1e-14).
constexpr double kLossBound = 1e-10;
constexpr double kGradBound = 1e-12;

class RegressionLossTest : public ::testing::TestWithParam<Regression> {};

// Differences away from SmoothL1's kink at |d| = beta and L1's at 0, so that finite differences
// see a smooth function and float rounding cannot flip a branch between kernel and reference.
// Returned in float precision so that kernel and reference see the same targets.
ref::Mat targets_away_from_kinks(const ref::Mat& pred, uint64_t seed, double beta) {
  ref::Mat t = pred + random_mat(pred.rows(), pred.cols(), seed, -2.5, 2.5);
  for (int64_t i = 0; i < t.size(); ++i) {
    const double d = std::abs(pred.data()[i] - t.data()[i]);
    if (std::abs(d - beta) < 1e-2 || d < 1e-2) t.data()[i] = pred.data()[i] - 0.3;
  }
  return t.cast<float>().cast<double>();  // what the device sees
}

// A mask with zeros and a non-binary weight; all-zero masks are tested separately.
ref::Vec random_mask(int64_t rows, uint64_t seed) {
  ref::Vec m = random_vec(rows, seed, 0.0, 1.0);
  for (int64_t r = 0; r < rows; ++r) m[r] = m[r] < 0.3 ? 0.0 : (m[r] < 0.9 ? 1.0 : 0.5);
  return m;
}

TEST_P(RegressionLossTest, ForwardAndBackwardMatchReference) {
  const Regression kind = GetParam();
  for (int rows : {1, 15, 16, 17, 63, 64, 65, 2000})
    for (int cols : {1, 66, 512})
      for (bool masked : {false, true}) {
        if (rows * cols > 200000) continue;
        const uint64_t seed = fresh_seed();
        const float beta = kind == Regression::smooth_l1 ? 0.7f : 1.0f;
        SCOPED_TRACE(std::string(ops::regression_name(kind)) + " rows=" + std::to_string(rows) +
                     " cols=" + std::to_string(cols) + " masked=" + std::to_string(masked) +
                     " seed=" + std::to_string(seed));
        const ref::Mat p = random_mat(rows, cols, seed, -2, 2);
        const ref::Mat t = targets_away_from_kinks(p, seed + 1, beta);
        const ref::Vec m = masked ? random_mask(rows, seed + 2) : ref::Vec();
        Guarded pred({rows, cols}, "pred"), target({rows, cols}, "target"), mask({rows}, "mask"),
            loss({1}, "loss"), d_pred({rows, cols}, "d_pred");
        pred.set(p);
        target.set(t);
        if (masked) mask.set(m);
        const Tensor mask_or_none = masked ? mask.tensor() : Tensor{};
        ops::regression_loss_forward(ctx(), kind, loss, pred, target, mask_or_none, beta);
        const double want = ref::regression_loss_forward(kind, p, t, m, beta);
        expect_nmse(loss.get(), ref::Vec::Constant(1, want), kLossBound, "loss");
        ops::regression_loss_backward(ctx(), kind, d_pred, pred, target, mask_or_none, beta, 3.0f);
        expect_nmse(d_pred.get_mat(rows, cols),
                    ref::regression_loss_backward(kind, p, t, m, beta, 3.0), kGradBound, "d_pred");
      }
}

TEST_P(RegressionLossTest, PaddedRowsAreIgnoredEvenWhenNotFinite) {
  const Regression kind = GetParam();
  const int rows = 9, cols = 5;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  ref::Mat p = random_mat(rows, cols, seed);
  const ref::Mat t = targets_away_from_kinks(p, seed + 1, 1.0);
  ref::Vec m = ref::Vec::Ones(rows);
  m[2] = m[7] = 0;
  const ref::Mat p_clean = p;
  p.row(2).setConstant(std::numeric_limits<double>::quiet_NaN());
  p.row(7).setConstant(std::numeric_limits<double>::infinity());
  Guarded pred({rows, cols}, "pred"), target({rows, cols}, "target"), mask({rows}, "mask"),
      loss({1}, "loss"), d_pred({rows, cols}, "d_pred");
  pred.set(p);
  target.set(t);
  mask.set(m);
  ops::regression_loss_forward(ctx(), kind, loss, pred, target, mask);
  expect_nmse(loss.get(),
              ref::Vec::Constant(1, ref::regression_loss_forward(kind, p_clean, t, m, 1.0)),
              kLossBound, "loss");
  ops::regression_loss_backward(ctx(), kind, d_pred, pred, target, mask, 1.0f, 1.0f);
  expect_nmse(d_pred.get_mat(rows, cols),
              ref::regression_loss_backward(kind, p_clean, t, m, 1.0, 1.0), kGradBound, "d_pred");
}

TEST_P(RegressionLossTest, AllPaddingGivesZero) {
  const Regression kind = GetParam();
  Guarded pred({4, 3}, "pred"), target({4, 3}, "target"), mask({4}, "mask"), loss({1}, "loss"),
      d_pred({4, 3}, "d_pred");
  pred.set(random_mat(4, 3, fresh_seed()));
  target.set(random_mat(4, 3, fresh_seed()));
  mask.set(ref::Vec(ref::Vec::Zero(4)));
  ops::regression_loss_forward(ctx(), kind, loss, pred, target, mask);
  ops::regression_loss_backward(ctx(), kind, d_pred, pred, target, mask, 1.0f, 1.0f);
  EXPECT_EQ(loss.get()[0], 0.0);
  EXPECT_EQ(d_pred.get().cwiseAbs().maxCoeff(), 0.0);
}

TEST_P(RegressionLossTest, ReferenceBackwardMatchesFiniteDifferences) {
  const Regression kind = GetParam();
  const int rows = 6, cols = 4;
  const double beta = 0.8;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat p = random_mat(rows, cols, seed, -2, 2);
  const ref::Mat t = targets_away_from_kinks(p, seed + 1, beta);
  const ref::Vec m = random_mask(rows, seed + 2);
  auto loss = [&](const ref::Vec& v) {
    return ref::regression_loss_forward(kind, as_mat(v, rows, cols), t, m, beta);
  };
  expect_gradient(loss, flat(p), flat(ref::regression_loss_backward(kind, p, t, m, beta, 1.0)),
                  1e-6, ops::regression_name(kind));
}

TEST(RegressionLoss, ShapeMismatchesAreClearErrors) {
  Guarded pred({4, 3}, "pred"), target({4, 2}, "bad_target"), ok_target({4, 3}, "target"),
      mask({5}, "bad_mask"), loss({2}, "bad_loss"), one({1}, "loss"), d_pred({3, 4}, "bad_d_pred");
  expect_error_naming(
      [&] { ops::regression_loss_forward(ctx(), Regression::l1, one, pred, target, Tensor{}); },
      "bad_target");
  expect_error_naming(
      [&] { ops::regression_loss_forward(ctx(), Regression::l1, one, pred, ok_target, mask); },
      "bad_mask");
  expect_error_naming(
      [&] { ops::regression_loss_forward(ctx(), Regression::l1, loss, pred, ok_target, Tensor{}); },
      "bad_loss");
  expect_error_naming(
      [&] {
        ops::regression_loss_backward(ctx(), Regression::mse, d_pred, pred, ok_target, Tensor{},
                                      1.0f, 1.0f);
      },
      "bad_d_pred");
}

INSTANTIATE_TEST_SUITE_P(All, RegressionLossTest,
                         ::testing::Values(Regression::l1, Regression::smooth_l1, Regression::mse),
                         [](const auto& info) {
                           return std::string(ops::regression_name(info.param));
                         });

}  // namespace
}  // namespace coamd::test
