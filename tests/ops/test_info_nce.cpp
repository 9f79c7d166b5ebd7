#include "expect_error.h"
#include "op_test.h"
#include "ops/info_nce.h"
#include "ref/info_nce.h"

namespace coamd::test {
namespace {

// Logits up to 10 in magnitude: float exp/log keep ~1e-6 relative error per probability and the
// losses sum up to a few hundred terms in float. NMSE expected ~1e-13; bound 1e-10.
constexpr double kBound = 1e-10;

// About a fifth of the entries excluded, the diagonal included: it must be ignored there.
ref::Mat random_exclusions(int n, uint64_t seed) {
  const ref::Mat u = random_mat(n, n, seed, 0.0, 1.0);
  return (u.array() < 0.2).cast<double>();
}

TEST(InfoNce, ForwardAndBackwardMatchReference) {
  for (int n : {1, 2, 15, 16, 17, 63, 64, 65, 256})
    for (float temperature : {0.1f, 0.4f})
      for (bool with_exclude : {false, true}) {
        const uint64_t seed = fresh_seed();
        SCOPED_TRACE("n=" + std::to_string(n) + " temperature=" + std::to_string(temperature) +
                     " exclude=" + std::to_string(with_exclude) + " seed=" + std::to_string(seed));
        const ref::Mat s = random_mat(n, n, seed);
        const ref::Mat x = with_exclude ? random_exclusions(n, seed + 1) : ref::Mat();
        Guarded sim({n, n}, "sim"), exclude({n, n}, "exclude"), loss({1}, "loss"),
            d_sim({n, n}, "d_sim");
        sim.set(s);
        if (with_exclude) exclude.set(x);
        const Tensor exclude_or_none = with_exclude ? exclude.tensor() : Tensor{};
        ops::info_nce_forward(ctx(), loss, sim, exclude_or_none, temperature);
        expect_nmse(loss.get(), ref::Vec::Constant(1, ref::info_nce_forward(s, x, temperature)),
                    kBound, "loss");
        ops::info_nce_backward(ctx(), d_sim, sim, exclude_or_none, temperature, 2.0f);
        expect_nmse(d_sim.get_mat(n, n), ref::info_nce_backward(s, x, temperature, 2.0), kBound,
                    "d_sim");
      }
}

TEST(InfoNce, ExcludingEverythingLeavesOnlyThePositives) {
  const int n = 6;
  const ref::Mat s = random_mat(n, n, fresh_seed());
  Guarded sim({n, n}, "sim"), exclude({n, n}, "exclude"), loss({1}, "loss"), d_sim({n, n}, "d_sim");
  sim.set(s);
  exclude.set(ref::Mat(ref::Mat::Ones(n, n)));
  ops::info_nce_forward(ctx(), loss, sim, exclude, 0.1f);
  ops::info_nce_backward(ctx(), d_sim, sim, exclude, 0.1f, 1.0f);
  EXPECT_NEAR(loss.get()[0], 0.0, 1e-6);  // each softmax has one entry: probability 1
  EXPECT_LE(d_sim.get().cwiseAbs().maxCoeff(), 1e-6);
}

// Confident positives: the loss is ~1e-5 and p - 1 on the diagonal as small; computed as
// lse - positive these would keep only a few correct digits in float.
TEST(InfoNce, ConfidentPositivesKeepRelativeAccuracy) {
  const int n = 17;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  ref::Mat s = random_mat(n, n, seed, -0.1, 0.1);
  s.diagonal() = random_vec(n, seed + 1, 0.85, 0.95);  // inexact products with 1 / temperature
  Guarded sim({n, n}, "sim"), loss({1}, "loss"), d_sim({n, n}, "d_sim");
  sim.set(s);
  ops::info_nce_forward(ctx(), loss, sim, Tensor{}, 0.1f);
  ops::info_nce_backward(ctx(), d_sim, sim, Tensor{}, 0.1f, 1.0f);
  const ref::Mat none;
  expect_nmse(loss.get(), ref::Vec::Constant(1, ref::info_nce_forward(s, none, 0.1f)), kBound,
              "loss");
  const ref::Mat want = ref::info_nce_backward(s, none, 0.1f, 1.0);
  expect_nmse(ref::Vec(d_sim.get_mat(n, n).diagonal()), ref::Vec(want.diagonal()), kBound,
              "diagonal of d_sim");
}

TEST(InfoNce, ReferenceBackwardMatchesFiniteDifferences) {
  const int n = 5;
  for (bool with_exclude : {false, true}) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("exclude=" + std::to_string(with_exclude) + " seed=" + std::to_string(seed));
    const ref::Mat s = random_mat(n, n, seed);
    const ref::Mat x = with_exclude ? random_exclusions(n, seed + 1) : ref::Mat();
    auto loss = [&](const ref::Vec& v) { return ref::info_nce_forward(as_mat(v, n, n), x, 0.3); };
    expect_gradient(loss, flat(s), flat(ref::info_nce_backward(s, x, 0.3, 1.0)), 1e-6, "info_nce");
  }
}

TEST(InfoNce, ShapeMismatchesAreClearErrors) {
  Guarded sim({4, 4}, "sim"), wide({4, 5}, "wide"), bad_exclude({3, 3}, "bad_exclude"),
      loss({1}, "loss"), bad_loss({2}, "bad_loss"), bad_d_sim({4, 3}, "bad_d_sim");
  expect_error_naming([&] { ops::info_nce_forward(ctx(), loss, wide, Tensor{}, 0.1f); }, "wide");
  expect_error_naming([&] { ops::info_nce_forward(ctx(), loss, sim, bad_exclude, 0.1f); },
                      "bad_exclude");
  expect_error_naming([&] { ops::info_nce_forward(ctx(), bad_loss, sim, Tensor{}, 0.1f); },
                      "bad_loss");
  expect_error_naming([&] { ops::info_nce_backward(ctx(), bad_d_sim, sim, Tensor{}, 0.1f, 1.0f); },
                      "bad_d_sim");
  EXPECT_THROW(ops::info_nce_forward(ctx(), loss, sim, Tensor{}, 0.0f), Error);
}

// Targets in range, with some rows ignored (negative or too large) when `ignore` is set.
std::vector<int32_t> random_targets(int rows, int classes, uint64_t seed, bool ignore) {
  const ref::Vec u = random_vec(rows, seed, 0.0, 1.0);
  std::vector<int32_t> t(rows);
  for (int r = 0; r < rows; ++r) {
    t[r] = std::min(classes - 1, static_cast<int>(u[r] * classes));
    if (ignore && r % 4 == 1) t[r] = r % 8 == 1 ? -1 : classes;
  }
  return t;
}

TEST(CrossEntropy, ForwardAndBackwardMatchReference) {
  for (int rows : {1, 16, 17, 65, 300})
    for (int classes : {1, 2, 15, 64, 65})
      for (bool ignore : {false, true}) {
        const uint64_t seed = fresh_seed();
        SCOPED_TRACE("rows=" + std::to_string(rows) + " classes=" + std::to_string(classes) +
                     " ignore=" + std::to_string(ignore) + " seed=" + std::to_string(seed));
        const ref::Mat l = random_mat(rows, classes, seed, -5, 5);
        const std::vector<int32_t> t = random_targets(rows, classes, seed + 1, ignore);
        Guarded logits({rows, classes}, "logits"), targets({rows}, "targets", DType::i32),
            loss({1}, "loss"), d_logits({rows, classes}, "d_logits");
        logits.set(l);
        targets.set_i32(t);
        ops::cross_entropy_forward(ctx(), loss, logits, targets);
        expect_nmse(loss.get(), ref::Vec::Constant(1, ref::cross_entropy_forward(l, t)), kBound,
                    "loss");
        ops::cross_entropy_backward(ctx(), d_logits, logits, targets, 0.5f);
        expect_nmse(d_logits.get_mat(rows, classes), ref::cross_entropy_backward(l, t, 0.5), kBound,
                    "d_logits");
      }
}

TEST(CrossEntropy, ConfidentRowsKeepRelativeAccuracy) {
  const int rows = 3, classes = 4;
  ref::Mat l = ref::Mat::Zero(rows, classes);
  const std::vector<int32_t> t = {0, 2, 3};
  for (int r = 0; r < rows; ++r) l(r, t[r]) = 12.0 + r;  // losses ~1e-5
  Guarded logits({rows, classes}, "logits"), targets({rows}, "targets", DType::i32),
      loss({1}, "loss"), d_logits({rows, classes}, "d_logits");
  logits.set(l);
  targets.set_i32(t);
  ops::cross_entropy_forward(ctx(), loss, logits, targets);
  ops::cross_entropy_backward(ctx(), d_logits, logits, targets, 1.0f);
  expect_nmse(loss.get(), ref::Vec::Constant(1, ref::cross_entropy_forward(l, t)), kBound, "loss");
  expect_nmse(d_logits.get_mat(rows, classes), ref::cross_entropy_backward(l, t, 1.0), kBound,
              "d_logits");
}

TEST(CrossEntropy, ReferenceBackwardMatchesFiniteDifferences) {
  const int rows = 6, classes = 4;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat l = random_mat(rows, classes, seed, -3, 3);
  const std::vector<int32_t> t = random_targets(rows, classes, seed + 1, true);
  auto loss = [&](const ref::Vec& v) {
    return ref::cross_entropy_forward(as_mat(v, rows, classes), t);
  };
  expect_gradient(loss, flat(l), flat(ref::cross_entropy_backward(l, t, 1.0)), 1e-6,
                  "cross_entropy");
}

TEST(CrossEntropy, ShapeMismatchesAreClearErrors) {
  Guarded logits({4, 3}, "logits"), targets({5}, "bad_targets", DType::i32),
      float_targets({4}, "float_targets"), loss({1}, "loss"), d_logits({4, 4}, "bad_d_logits"),
      ok_targets({4}, "targets", DType::i32);
  expect_error_naming([&] { ops::cross_entropy_forward(ctx(), loss, logits, targets); },
                      "bad_targets");
  expect_error_naming([&] { ops::cross_entropy_forward(ctx(), loss, logits, float_targets); },
                      "float_targets");
  expect_error_naming(
      [&] { ops::cross_entropy_backward(ctx(), d_logits, logits, ok_targets, 1.0f); },
      "bad_d_logits");
}

}  // namespace
}  // namespace coamd::test
