#include "op_test.h"
#include "ops/l2_normalize.h"
#include "ref/l2_normalize.h"

namespace coamd::test {
namespace {

// Rows of norm at least 0.25 (the float rounding of a one-column row's gradient, which is zero,
// grows as 1 / norm), with row 1 (when present) tiny enough to be clamped to eps.
ref::Mat rows_with_a_tiny_one(int rows, int cols, uint64_t seed, double eps) {
  ref::Mat x =
      random_mat(rows, cols, seed).unaryExpr([](double v) { return v < 0 ? v - 0.25 : v + 0.25; });
  if (rows > 1) x.row(1) *= 0.1 * eps / (x.row(1).norm() + 1e-30);
  return x;
}

TEST(L2Normalize, ForwardAndBackwardMatchReference) {
  const double eps = 1e-6;
  for (int cols : {1, 15, 16, 17, 63, 64, 65, 512})
    for (int rows : {1, 3, 17}) {
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE("rows=" + std::to_string(rows) + " cols=" + std::to_string(cols) +
                   " seed=" + std::to_string(seed));
      const ref::Mat x = rows_with_a_tiny_one(rows, cols, seed, eps);
      const ref::Mat g = random_mat(rows, cols, seed + 1);
      Guarded in({rows, cols}, "in"), out({rows, cols}, "out"), norm({rows}, "norm"),
          d_out({rows, cols}, "d_out"), d_in({rows, cols}, "d_in");
      in.set(x);
      d_out.set(g);
      ops::l2_normalize_forward(ctx(), out, norm, in, float(eps));
      ops::l2_normalize_backward(ctx(), d_in, d_out, out, norm);
      const auto want = ref::l2_normalize_forward(x, eps);
      expect_nmse(out.get_mat(rows, cols), want.out, 1e-12, "out");
      expect_nmse(norm.get(), want.norm, 1e-12, "norm");
      expect_nmse(d_in.get_mat(rows, cols), ref::l2_normalize_backward(g, want.out, want.norm),
                  1e-11, "d_in");
    }
}

TEST(L2Normalize, InPlaceBackward) {
  const int rows = 4, cols = 33;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const auto fwd = ref::l2_normalize_forward(random_mat(rows, cols, seed), 1e-12);
  const ref::Mat g = random_mat(rows, cols, seed + 1);
  Guarded out({rows, cols}, "out"), norm({rows}, "norm"), grad({rows, cols}, "grad");
  out.set(fwd.out);
  norm.set(fwd.norm);
  grad.set(g);
  ops::l2_normalize_backward(ctx(), grad, grad, out, norm);
  expect_nmse(grad.get_mat(rows, cols), ref::l2_normalize_backward(g, fwd.out, fwd.norm), 1e-11,
              "d_in");
}

TEST(L2Normalize, ReferenceBackwardMatchesFiniteDifferences) {
  const int rows = 3, cols = 5;
  const double eps = 1e-3;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  // Row 1 is clamped; finite differences of 1e-6 stay inside the clamped region.
  ref::Mat x = random_mat(rows, cols, seed);
  x.row(1) *= 0.5 * eps / x.row(1).norm();
  const ref::Mat g = random_mat(rows, cols, seed + 1);
  const auto fwd = ref::l2_normalize_forward(x, eps);
  auto loss = [&](const ref::Vec& v) {
    return flat(ref::l2_normalize_forward(as_mat(v, rows, cols), eps).out).dot(flat(g));
  };
  expect_gradient(loss, flat(x), flat(ref::l2_normalize_backward(g, fwd.out, fwd.norm)), 1e-6,
                  "d_in");
}

TEST(L2Normalize, WrongNormShapeIsAClearError) {
  Guarded in({4, 8}, "in"), out({4, 8}, "out"), norm({8}, "norm");
  try {
    ops::l2_normalize_forward(ctx(), out, norm, in, 1e-12f);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("'norm'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace coamd::test
