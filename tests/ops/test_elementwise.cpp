#include "ops/elementwise.h"

#include "expect_error.h"
#include "op_test.h"
#include "ref/elementwise.h"

namespace coamd::test {
namespace {

// Sizes at the edges, one large non-multiple of 64, and the empty tensor.
const std::vector<int> kSizes = {0, 1, 15, 16, 17, 63, 64, 65, 1000, 4097};

// Single float roundings of float inputs: NMSE ~1e-15, bound 1e-12.
constexpr double kBound = 1e-12;

std::string trace(const char* op, int n, uint64_t seed) {
  return std::string(op) + " n=" + std::to_string(n) + " seed=" + std::to_string(seed);
}

TEST(Elementwise, AddAndMulMatchReference) {
  for (int n : kSizes) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(trace("add/mul", n, seed));
    const ref::Vec a = random_vec(n, seed), b = random_vec(n, seed + 1, -2.0, 2.0);
    Guarded ga({n}, "a"), gb({n}, "b"), sum({n}, "sum"), product({n}, "product");
    ga.set(a);
    gb.set(b);
    ops::add_forward(ctx(), sum, ga, gb);
    ops::mul_forward(ctx(), product, ga, gb);
    expect_nmse(sum.get(), ref::add_forward(a, b), kBound, "add_forward");
    expect_nmse(product.get(), ref::mul_forward(a, b), kBound, "mul_forward");
  }
}

TEST(Elementwise, AddInPlaceAndAcrossShapesOfEqualSize) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Vec a = random_vec(130, seed), b = random_vec(130, seed + 1);
  Guarded ga({2, 65}, "a"), gb({130}, "b");
  ga.set(a);
  gb.set(b);
  ops::add_forward(ctx(), ga, ga, gb);
  expect_nmse(ga.get(), ref::add_forward(a, b), kBound, "add_forward in place");
}

TEST(Elementwise, ScaleAndAxpyMatchReference) {
  for (int n : kSizes) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(trace("scale/axpy", n, seed));
    const ref::Vec x = random_vec(n, seed), y = random_vec(n, seed + 1);
    const float alpha = static_cast<float>(random_vec(1, seed + 2, -3.0, 3.0)[0]);
    Guarded gx({n}, "x"), gy({n}, "y"), scaled({n}, "scaled");
    gx.set(x);
    gy.set(y);
    ops::scale_forward(ctx(), scaled, gx, alpha);
    ops::axpy(ctx(), gy, gx, alpha);
    expect_nmse(scaled.get(), ref::scale_forward(x, alpha), kBound, "scale_forward");
    expect_nmse(gy.get(), ref::axpy(y, x, alpha), kBound, "axpy");
  }
}

TEST(Elementwise, MulBackwardMatchesReferenceWithEitherGradientSkipped) {
  for (int n : kSizes) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(trace("mul_backward", n, seed));
    const ref::Vec a = random_vec(n, seed), b = random_vec(n, seed + 1), g = random_vec(n, seed + 2);
    const auto [want_a, want_b] = ref::mul_backward(g, a, b);
    Guarded ga({n}, "a"), gb({n}, "b"), d_out({n}, "d_out");
    ga.set(a);
    gb.set(b);
    d_out.set(g);
    {
      Guarded d_a({n}, "d_a"), d_b({n}, "d_b");
      ops::mul_backward(ctx(), d_a, d_b, d_out, ga, gb);
      expect_nmse(d_a.get(), want_a, kBound, "d_a (both)");
      expect_nmse(d_b.get(), want_b, kBound, "d_b (both)");
    }
    {
      Guarded d_a({n}, "d_a");
      ops::mul_backward(ctx(), d_a, Tensor{}, d_out, ga, gb);
      expect_nmse(d_a.get(), want_a, kBound, "d_a (only)");
    }
    {
      Guarded d_b({n}, "d_b");
      ops::mul_backward(ctx(), Tensor{}, d_b, d_out, ga, gb);
      expect_nmse(d_b.get(), want_b, kBound, "d_b (only)");
    }
  }
}

// Bound: central differences of a bilinear function are exact up to rounding (~1e-10).
TEST(Elementwise, ReferenceMulBackwardMatchesFiniteDifferences) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int n = 17;
  const ref::Vec a = random_vec(n, seed), b = random_vec(n, seed + 1), g = random_vec(n, seed + 2);
  const auto [d_a, d_b] = ref::mul_backward(g, a, b);
  expect_gradient([&](const ref::Vec& x) { return ref::mul_forward(x, b).dot(g); }, a, d_a, 1e-6,
                  "d_a");
  expect_gradient([&](const ref::Vec& x) { return ref::mul_forward(a, x).dot(g); }, b, d_b, 1e-6,
                  "d_b");
}

TEST(Elementwise, SizeMismatchNamesTheTensor) {
  Guarded a({16}, "a"), b({17}, "b_odd"), out({16}, "out");
  expect_error_naming([&] { ops::add_forward(ctx(), out, a, b); }, "b_odd");
  expect_error_naming([&] { ops::mul_forward(ctx(), out, b, a); }, "b_odd");
  expect_error_naming([&] { ops::axpy(ctx(), out, b, 1.0f); }, "b_odd");
  expect_error_naming([&] { ops::scale_forward(ctx(), b, a, 1.0f); }, "b_odd");
  expect_error_naming([&] { ops::mul_backward(ctx(), b, Tensor{}, out, a, a); }, "b_odd");
}

}  // namespace
}  // namespace coamd::test
