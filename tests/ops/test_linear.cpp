#include "expect_error.h"
#include "op_test.h"
#include "ops/linear.h"
#include "ref/linear.h"

namespace coamd::test {
namespace {

// float GEMMs and sums against double on one-signed data: relative errors up to ~1e-6 for the
// longest (1000-row) sums, so NMSE up to ~1e-12; typical ~1e-14.
constexpr double kBound = 1e-11;

// One-signed data [kLo, kHi) wherever sums are compared: a sum of a few random-signed terms can
// cancel to ~0, where float's relative error, and so a one-value NMSE, is unbounded.
constexpr double kLo = 0.1, kHi = 1.0;

struct Dims {
  int rows, in_f, out_f;
};

std::string describe(const Dims& d, uint64_t seed) {
  return "rows=" + std::to_string(d.rows) + " in=" + std::to_string(d.in_f) +
         " out=" + std::to_string(d.out_f) + " seed=" + std::to_string(seed);
}

std::vector<Dims> cases() {
  std::vector<Dims> all;
  for (int rows : kEdgeSizes)
    for (auto [in_f, out_f] :
         std::vector<std::pair<int, int>>{{1, 16}, {17, 64}, {65, 15}, {64, 65}})
      all.push_back({rows, in_f, out_f});
  all.push_back({1000, 33, 66});  // long columns: the two-stage bias reduction
  return all;
}

TEST(Linear, ForwardMatchesReference) {
  for (const Dims& d : cases())
    for (bool with_bias : {true, false}) {
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE(describe(d, seed) + " bias=" + std::to_string(with_bias));
      const ref::Mat x = random_mat(d.rows, d.in_f, seed, kLo, kHi);
      const ref::Mat w = random_mat(d.out_f, d.in_f, seed + 1, kLo, kHi);
      const ref::Vec b = with_bias ? random_vec(d.out_f, seed + 2, kLo, kHi) : ref::Vec();
      Guarded in({d.rows, d.in_f}, "in"), weight({d.out_f, d.in_f}, "weight"),
          bias({d.out_f}, "bias"), out({d.rows, d.out_f}, "out");
      in.set(x);
      weight.set(w);
      if (with_bias) bias.set(b);
      ops::linear_forward(ctx(), out, in, weight, with_bias ? bias.tensor() : Tensor{});
      expect_nmse(out.get_mat(d.rows, d.out_f), ref::linear_forward(x, w, b), kBound, "out");
      bias.get();  // guards of the unused bias stay intact
    }
}

TEST(Linear, ForwardTreatsLeadingDimensionsAsRows) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat x = random_mat(3 * 17, 20, seed), w = random_mat(9, 20, seed + 1);
  const ref::Vec b = random_vec(9, seed + 2);
  Guarded in({3, 17, 20}, "in"), weight({9, 20}, "weight"), bias({9}, "bias"),
      out({3, 17, 9}, "out");
  in.set(x);
  weight.set(w);
  bias.set(b);
  ops::linear_forward(ctx(), out, in, weight, bias);
  expect_nmse(out.get_mat(51, 9), ref::linear_forward(x, w, b), kBound, "out");
}

TEST(Linear, BackwardMatchesReferenceAndAccumulatesParameterGradients) {
  for (const Dims& d : cases()) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(describe(d, seed));
    const ref::Mat x = random_mat(d.rows, d.in_f, seed, kLo, kHi),
                   w = random_mat(d.out_f, d.in_f, seed + 1, kLo, kHi);
    const ref::Mat g = random_mat(d.rows, d.out_f, seed + 2, kLo, kHi);
    const ref::Mat w0 = random_mat(d.out_f, d.in_f, seed + 3, kLo, kHi);  // gradients already there
    const ref::Vec b0 = random_vec(d.out_f, seed + 4, kLo, kHi);
    Guarded in({d.rows, d.in_f}, "in"), weight({d.out_f, d.in_f}, "weight"),
        d_out({d.rows, d.out_f}, "d_out"), d_in({d.rows, d.in_f}, "d_in"),
        d_weight({d.out_f, d.in_f}, "d_weight"), d_bias({d.out_f}, "d_bias");
    in.set(x);
    weight.set(w);
    d_out.set(g);
    d_weight.set(w0);
    d_bias.set(b0);
    ops::linear_backward(ctx(), d_in, d_weight, d_bias, d_out, in, weight);
    const ref::LinearGrads want = ref::linear_backward(g, x, w);
    expect_nmse(d_in.get_mat(d.rows, d.in_f), want.d_in, kBound, "d_in");
    expect_nmse(d_weight.get_mat(d.out_f, d.in_f), ref::Mat(w0 + want.d_weight), kBound,
                "d_weight");
    expect_nmse(d_bias.get(), ref::Vec(b0 + want.d_bias), kBound, "d_bias");
  }
}

TEST(Linear, BackwardSkipsEmptyGradientsAndIsDeterministic) {
  const Dims d{300, 7, 66};
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE(describe(d, seed));
  const ref::Mat x = random_mat(d.rows, d.in_f, seed, kLo, kHi),
                 w = random_mat(d.out_f, d.in_f, seed + 1, kLo, kHi);
  const ref::Mat g = random_mat(d.rows, d.out_f, seed + 2, kLo, kHi);
  Guarded in({d.rows, d.in_f}, "in"), weight({d.out_f, d.in_f}, "weight"),
      d_out({d.rows, d.out_f}, "d_out"), d_weight({d.out_f, d.in_f}, "d_weight"),
      d_bias({d.out_f}, "d_bias");
  in.set(x);
  weight.set(w);
  d_out.set(g);
  std::vector<ref::Vec> runs;
  for (int run = 0; run < 2; ++run) {
    d_weight.set(ref::Vec(ref::Vec::Zero(d.out_f * d.in_f)));
    d_bias.set(ref::Vec(ref::Vec::Zero(d.out_f)));
    ops::linear_backward(ctx(), Tensor{}, d_weight, d_bias, d_out, in, weight);
    runs.push_back(d_bias.get());
  }
  const ref::LinearGrads want = ref::linear_backward(g, x, w);
  expect_nmse(d_weight.get_mat(d.out_f, d.in_f), want.d_weight, kBound, "d_weight");
  expect_nmse(runs[0], want.d_bias, kBound, "d_bias");
  EXPECT_TRUE(runs[0] == runs[1]) << "the bias gradient differs between identical runs";
  ops::linear_backward(ctx(), Tensor{}, d_weight, Tensor{}, d_out, in, weight);
  EXPECT_TRUE(d_bias.get() == runs[1]) << "an empty d_bias must leave d_bias alone";
}

TEST(Linear, ReferenceBackwardMatchesFiniteDifferences) {
  const int rows = 5, in_f = 4, out_f = 3;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat x = random_mat(rows, in_f, seed), w = random_mat(out_f, in_f, seed + 1);
  const ref::Vec b = random_vec(out_f, seed + 2);
  const ref::Mat g = random_mat(rows, out_f, seed + 3);
  const ref::LinearGrads grads = ref::linear_backward(g, x, w);
  auto loss = [&](const ref::Mat& xx, const ref::Mat& ww, const ref::Vec& bb) {
    return ref::linear_forward(xx, ww, bb).cwiseProduct(g).sum();
  };
  expect_gradient([&](const ref::Vec& v) { return loss(as_mat(v, rows, in_f), w, b); }, flat(x),
                  flat(grads.d_in), 1e-6, "d_in");
  expect_gradient([&](const ref::Vec& v) { return loss(x, as_mat(v, out_f, in_f), b); }, flat(w),
                  flat(grads.d_weight), 1e-6, "d_weight");
  expect_gradient([&](const ref::Vec& v) { return loss(x, w, v); }, b, grads.d_bias, 1e-6,
                  "d_bias");
}

TEST(Linear, ShapeMismatchesAreClearErrors) {
  Guarded in({4, 8}, "in"), weight({5, 8}, "weight"), bad_weight({5, 7}, "bad_weight"),
      out({4, 5}, "out"), bad_out({3, 5}, "bad_out"), bias({6}, "bias"), d_w({8, 5}, "d_w");
  expect_error_naming([&] { ops::linear_forward(ctx(), out, in, bad_weight, Tensor{}); }, "in");
  expect_error_naming([&] { ops::linear_forward(ctx(), bad_out, in, weight, Tensor{}); },
                      "bad_out");
  expect_error_naming([&] { ops::linear_forward(ctx(), out, in, weight, bias); }, "bias");
  expect_error_naming([&] { ops::linear_backward(ctx(), in, d_w, Tensor{}, out, in, weight); },
                      "d_w");
  expect_error_naming(
      [&] { ops::linear_backward(ctx(), out, Tensor{}, Tensor{}, out, in, weight); }, "out");
}

}  // namespace
}  // namespace coamd::test
