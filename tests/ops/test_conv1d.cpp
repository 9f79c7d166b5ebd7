#include "expect_error.h"
#include "op_test.h"
#include "ops/conv1d.h"
#include "ref/conv1d.h"

namespace coamd::test {
namespace {

using ops::Conv1dShape;

// float GEMMs and sums against double on one-signed data: relative errors up to ~1e-6 for the
// longest (1000-row) sums, so NMSE up to ~1e-12; typical ~1e-14.
constexpr double kBound = 1e-11;

// One-signed data [kLo, kHi) wherever sums are compared: a sum of a few random-signed terms can
// cancel to ~0, where float's relative error, and so a one-value NMSE, is unbounded.
constexpr double kLo = 0.1, kHi = 1.0;

struct Taps {
  int kernel, stride, padding, dilation;
};

// The autoencoder's convolutions (k3 p1, k4 s2 p1, dilated k3 with padding d, k1) plus shapes
// that stress the index arithmetic: stride 3, even kernel without padding, k1 with padding.
const std::vector<Taps> kTaps = {{3, 1, 1, 1}, {4, 2, 1, 1}, {3, 1, 3, 3}, {3, 1, 9, 9},
                                 {1, 1, 0, 1}, {5, 3, 2, 2}, {2, 1, 0, 1}, {1, 2, 1, 1}};

std::string describe(const Conv1dShape& s, uint64_t seed) {
  return "B=" + std::to_string(s.batch) + " T=" + std::to_string(s.length_in) +
         " Cin=" + std::to_string(s.channels_in) + " Cout=" + std::to_string(s.channels_out) +
         " K=" + std::to_string(s.kernel) + " s=" + std::to_string(s.stride) +
         " p=" + std::to_string(s.padding) + " d=" + std::to_string(s.dilation) +
         " seed=" + std::to_string(seed);
}

std::vector<Conv1dShape> cases() {
  std::vector<Conv1dShape> all;
  for (const Taps& t : kTaps)
    for (int length : {1, 4, 15, 17, 64, 65}) {
      Conv1dShape s{length % 2 ? 2 : 1, length, 3, 5, t.kernel, t.stride, t.padding, t.dilation};
      if (s.length_out() >= 1) all.push_back(s);
    }
  all.push_back({2, 64, 66, 17, 3, 1, 1, 1});  // the stems' 66 input channels
  all.push_back({1, 33, 64, 65, 4, 2, 1, 1});  // down-sampling with channel counts at an edge
  all.push_back({2, 20, 17, 16, 3, 1, 9, 9});  // dilation 9 with more channels
  return all;
}

Shape in_shape(const Conv1dShape& s) { return {s.batch, s.length_in, s.channels_in}; }
Shape out_shape(const Conv1dShape& s) { return {s.batch, s.length_out(), s.channels_out}; }
Shape weight_shape(const Conv1dShape& s) { return {s.channels_out, s.kernel, s.channels_in}; }

// A workspace with guards: an im2col that overruns its size corrupts them.
Guarded workspace_for(const Conv1dShape& s) {
  return Guarded({std::max<int64_t>(1, ops::conv1d_workspace_size(s))}, "workspace");
}

TEST(Conv1d, LengthOutFollowsPyTorch) {
  EXPECT_EQ((Conv1dShape{1, 64, 1, 1, 4, 2, 1, 1}.length_out()), 32);
  EXPECT_EQ((Conv1dShape{1, 65, 1, 1, 4, 2, 1, 1}.length_out()), 32);
  EXPECT_EQ((Conv1dShape{1, 4, 1, 1, 3, 1, 9, 9}.length_out()), 4);
  EXPECT_EQ((Conv1dShape{1, 1, 1, 1, 4, 2, 1, 1}.length_out()), 0);  // does not fit
  EXPECT_EQ((Conv1dShape{1, 2, 1, 1, 4, 2, 1, 1}.length_out()), 1);
}

TEST(Conv1d, ForwardAndBackwardMatchReference) {
  for (const Conv1dShape& s : cases())
    for (bool with_bias : {true, false}) {
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE(describe(s, seed) + " bias=" + std::to_string(with_bias));
      const int64_t n_in = shape_numel(in_shape(s)), n_out = shape_numel(out_shape(s));
      const int64_t n_w = shape_numel(weight_shape(s));
      const ref::Vec x = random_vec(n_in, seed, kLo, kHi), w = random_vec(n_w, seed + 1, kLo, kHi);
      const ref::Vec b = with_bias ? random_vec(s.channels_out, seed + 2, kLo, kHi) : ref::Vec();
      const ref::Vec g = random_vec(n_out, seed + 3, kLo, kHi);
      const ref::Vec w0 = random_vec(n_w, seed + 4, kLo, kHi),
                     b0 = random_vec(s.channels_out, seed + 5, kLo, kHi);
      Guarded in(in_shape(s), "in"), weight(weight_shape(s), "weight"),
          bias({s.channels_out}, "bias"), out(out_shape(s), "out"), d_out(out_shape(s), "d_out"),
          d_in(in_shape(s), "d_in"), d_weight(weight_shape(s), "d_weight"),
          d_bias({s.channels_out}, "d_bias");
      Guarded ws = workspace_for(s);
      in.set(x);
      weight.set(w);
      if (with_bias) bias.set(b);
      d_out.set(g);
      d_weight.set(w0);
      d_bias.set(b0);
      const Tensor bias_or_none = with_bias ? bias.tensor() : Tensor{};
      const Tensor d_bias_or_none = with_bias ? d_bias.tensor() : Tensor{};
      ops::conv1d_forward(ctx(), s, out, in, weight, bias_or_none, ws);
      expect_nmse(out.get(), ref::conv1d_forward(s, x, w, b), kBound, "out");
      ops::conv1d_backward(ctx(), s, d_in, d_weight, d_bias_or_none, d_out, in, weight, ws);
      const ref::Conv1dGrads want = ref::conv1d_backward(s, g, x, w);
      expect_nmse(d_in.get(), want.d_in, kBound, "d_in");
      expect_nmse(d_weight.get(), ref::Vec(w0 + want.d_weight), kBound, "d_weight");
      const ref::Vec d_bias_got = d_bias.get();
      if (with_bias)
        expect_nmse(d_bias_got, ref::Vec(b0 + want.d_bias), kBound, "d_bias");
      else
        EXPECT_TRUE(d_bias_got == b0) << "an empty d_bias must leave d_bias alone";
      ws.get();
    }
}

TEST(Conv1d, BackwardWithoutInputGradient) {
  const Conv1dShape s{2, 17, 4, 6, 3, 1, 3, 3};
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE(describe(s, seed));
  const ref::Vec x = random_vec(shape_numel(in_shape(s)), seed);
  const ref::Vec w = random_vec(shape_numel(weight_shape(s)), seed + 1);
  const ref::Vec g = random_vec(shape_numel(out_shape(s)), seed + 2);
  Guarded in(in_shape(s), "in"), weight(weight_shape(s), "weight"), d_out(out_shape(s), "d_out"),
      d_weight(weight_shape(s), "d_weight"), d_bias({s.channels_out}, "d_bias");
  Guarded ws = workspace_for(s);
  in.set(x);
  weight.set(w);
  d_out.set(g);
  d_weight.set(ref::Vec(ref::Vec::Zero(w.size())));
  d_bias.set(ref::Vec(ref::Vec::Zero(s.channels_out)));
  ops::conv1d_backward(ctx(), s, Tensor{}, d_weight, d_bias, d_out, in, weight, ws);
  const ref::Conv1dGrads want = ref::conv1d_backward(s, g, x, w);
  expect_nmse(d_weight.get(), want.d_weight, kBound, "d_weight");
  expect_nmse(d_bias.get(), want.d_bias, kBound, "d_bias");
}

TEST(Conv1d, ReferenceBackwardMatchesFiniteDifferences) {
  for (const Taps& t : kTaps) {
    const Conv1dShape s{2, 7, 2, 3, t.kernel, t.stride, t.padding, t.dilation};
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(describe(s, seed));
    const ref::Vec x = random_vec(shape_numel(in_shape(s)), seed);
    const ref::Vec w = random_vec(shape_numel(weight_shape(s)), seed + 1);
    const ref::Vec b = random_vec(s.channels_out, seed + 2);
    const ref::Vec g = random_vec(shape_numel(out_shape(s)), seed + 3);
    const ref::Conv1dGrads grads = ref::conv1d_backward(s, g, x, w);
    auto loss = [&](const ref::Vec& xx, const ref::Vec& ww, const ref::Vec& bb) {
      return ref::conv1d_forward(s, xx, ww, bb).dot(g);
    };
    expect_gradient([&](const ref::Vec& v) { return loss(v, w, b); }, x, grads.d_in, 1e-6, "d_in");
    expect_gradient([&](const ref::Vec& v) { return loss(x, v, b); }, w, grads.d_weight, 1e-6,
                    "d_weight");
    expect_gradient([&](const ref::Vec& v) { return loss(x, w, v); }, b, grads.d_bias, 1e-6,
                    "d_bias");
  }
}

TEST(Conv1d, ShapeMismatchesAreClearErrors) {
  const Conv1dShape s{2, 8, 3, 4, 3, 1, 1, 1};
  Guarded in(in_shape(s), "in"), weight(weight_shape(s), "weight"), out(out_shape(s), "out"),
      bad_in({2, 9, 3}, "bad_in"), bad_weight({4, 3, 2}, "bad_weight"), bias({5}, "bias"),
      small_ws({10}, "small_ws");
  Guarded ws = workspace_for(s);
  expect_error_naming([&] { ops::conv1d_forward(ctx(), s, out, bad_in, weight, Tensor{}, ws); },
                      "bad_in");
  expect_error_naming([&] { ops::conv1d_forward(ctx(), s, out, in, bad_weight, Tensor{}, ws); },
                      "bad_weight");
  expect_error_naming([&] { ops::conv1d_forward(ctx(), s, out, in, weight, bias, ws); }, "bias");
  expect_error_naming([&] { ops::conv1d_forward(ctx(), s, out, in, weight, Tensor{}, small_ws); },
                      "small_ws");
  expect_error_naming(
      [&] { ops::conv1d_backward(ctx(), s, bad_in, Tensor{}, Tensor{}, out, in, weight, ws); },
      "bad_in");
  const Conv1dShape no_fit{1, 1, 3, 4, 4, 2, 1, 1};
  EXPECT_THROW(ops::conv1d_forward(ctx(), no_fit, out, in, weight, Tensor{}, ws), Error);
}

}  // namespace
}  // namespace coamd::test
