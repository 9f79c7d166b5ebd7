#include "expect_error.h"
#include "op_test.h"
#include "ops/gru.h"
#include "ref/gru.h"

namespace coamd::test {
namespace {

struct Case {
  int B, T, I, H;
  bool reverse, biases;
};

// Every edge size as the hidden width, each with another edge size as the input width, short and
// long sequences, both directions; every other case without biases.
std::vector<Case> cases() {
  const int batches[] = {1, 3, 17}, lengths[] = {1, 5, 17, 16, 2, 9, 65};
  std::vector<Case> out;
  for (size_t k = 0; k < kEdgeSizes.size(); ++k)
    for (bool reverse : {false, true})
      out.push_back({batches[k % 3], lengths[k], kEdgeSizes[(3 * k + 2) % kEdgeSizes.size()],
                     kEdgeSizes[k], reverse, k % 2 == 0});
  out.push_back({8, 49, 96, 80, true, true});  // an evaluator-like shape (T/4 steps of 196 frames)
  return out;
}

std::string describe(const Case& c, uint64_t seed) {
  return "B=" + std::to_string(c.B) + " T=" + std::to_string(c.T) + " I=" + std::to_string(c.I) +
         " H=" + std::to_string(c.H) + " reverse=" + std::to_string(c.reverse) +
         " biases=" + std::to_string(c.biases) + " seed=" + std::to_string(seed);
}

// PyTorch's initialisation range, U(-1/sqrt(H), 1/sqrt(H)), so the gates do not saturate.
ref::GruParams random_params(int I, int H, bool biases, uint64_t seed) {
  const double a = 1.0 / std::sqrt(double(H));
  return {random_mat(3 * H, I, seed, -a, a), random_mat(3 * H, H, seed + 1, -a, a),
          biases ? random_vec(3 * H, seed + 2, -a, a) : ref::Vec(),
          biases ? random_vec(3 * H, seed + 3, -a, a) : ref::Vec()};
}

// The parameters (or their gradient buffers) on the device, filled with `values`.
struct DeviceParams {
  Guarded weight_ih, weight_hh, bias_ih, bias_hh;
  DeviceParams(int I, int H, const std::string& prefix)
      : weight_ih({3 * H, I}, prefix + "weight_ih"), weight_hh({3 * H, H}, prefix + "weight_hh"),
        bias_ih({3 * H}, prefix + "bias_ih"), bias_hh({3 * H}, prefix + "bias_hh") {}
  void set(const ref::GruParams& p) {
    weight_ih.set(p.weight_ih);
    weight_hh.set(p.weight_hh);
    if (p.bias_ih.size()) bias_ih.set(p.bias_ih);
    if (p.bias_hh.size()) bias_hh.set(p.bias_hh);
  }
  ops::GruParams tensors(bool biases) const {
    return {weight_ih, weight_hh, biases ? bias_ih.tensor() : Tensor(),
            biases ? bias_hh.tensor() : Tensor()};
  }
};

// One case's inputs on the host and the device, and the forward's outputs.
struct GruRun {
  Case c;
  ops::GruShape shape;
  std::vector<int> lengths;
  ref::Mat x, h;
  ref::GruParams p;
  Guarded in, len, h0, out, final, gates, workspace;
  DeviceParams params;

  GruRun(const Case& c_, uint64_t seed)
      : c(c_), shape{c.B, c.T, c.I, c.H, c.reverse}, lengths(random_lengths(c.B, c.T, seed)),
        x(random_mat(int64_t{c.B} * c.T, c.I, seed + 1)), h(random_mat(c.B, c.H, seed + 2)),
        p(random_params(c.I, c.H, c.biases, seed + 3)), in({c.B, c.T, c.I}, "in"),
        len({c.B}, "lengths", DType::i32), h0({c.B, c.H}, "h0"), out({c.B, c.T, c.H}, "out"),
        final({c.B, c.H}, "final"), gates({c.B, c.T, 4 * c.H}, "gates"),
        workspace({int64_t(ops::gru_workspace_size(shape))}, "workspace"), params(c.I, c.H, "") {
    in.set(x);
    len.set_i32(lengths);
    h0.set(h);
    params.set(p);
    ops::gru_forward(ctx(), shape, out, final, gates, workspace, in, len, h0,
                     params.tensors(c.biases));
  }
};

TEST(Gru, ForwardMatchesReference) {
  for (const Case& c : cases()) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(describe(c, seed));
    GruRun run(c, seed);
    const auto want = ref::gru_forward(run.x, run.lengths, run.h, run.p, c.reverse);
    expect_nmse(run.out.get_mat(int64_t{c.B} * c.T, c.H), want.out, 1e-10, "out");
    expect_nmse(run.final.get_mat(c.B, c.H), want.final, 1e-10, "final");
    EXPECT_TRUE(run.gates.get().allFinite()) << "gates left unwritten";
  }
}

TEST(Gru, BackwardMatchesReferenceAndAccumulatesParameterGradients) {
  for (const Case& c : cases()) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(describe(c, seed));
    GruRun run(c, seed);
    // Every other case only has a gradient of the final state (the evaluator's use), skips d_h0
    // and lets the device bias gradients be empty too.
    const bool full = c.T % 2 == 1;
    const int64_t frames = int64_t{c.B} * c.T;
    const ref::Mat g_out = full ? random_mat(frames, c.H, seed + 10) : ref::Mat();
    const ref::Mat g_final = random_mat(c.B, c.H, seed + 11);
    const ref::GruParams before = random_params(c.I, c.H, true, seed + 12);
    Guarded d_out({c.B, c.T, c.H}, "d_out"), d_final({c.B, c.H}, "d_final"),
        d_in({c.B, c.T, c.I}, "d_in"), d_h0({c.B, c.H}, "d_h0");
    if (full) d_out.set(g_out);
    d_final.set(g_final);
    DeviceParams d_params(c.I, c.H, "d_");
    d_params.set(before);
    ops::gru_backward(ctx(), run.shape, d_in, full ? d_h0.tensor() : Tensor(),
                      d_params.tensors(c.biases), run.workspace, full ? d_out.tensor() : Tensor(),
                      d_final, run.in, run.len, run.h0, run.out, run.gates,
                      run.params.tensors(c.biases));
    const auto want =
        ref::gru_backward(g_out, g_final, run.x, run.lengths, run.h, run.p, c.reverse);
    expect_nmse(d_in.get_mat(frames, c.I), want.d_in, 1e-9, "d_in");
    if (full) expect_nmse(d_h0.get_mat(c.B, c.H), want.d_h0, 1e-9, "d_h0");
    expect_nmse(d_params.weight_ih.get_mat(3 * c.H, c.I),
                before.weight_ih + want.d_params.weight_ih, 1e-9, "d_weight_ih");
    expect_nmse(d_params.weight_hh.get_mat(3 * c.H, c.H),
                before.weight_hh + want.d_params.weight_hh, 1e-9, "d_weight_hh");
    // Skipped bias gradients stay untouched.
    expect_nmse(d_params.bias_ih.get(),
                c.biases ? ref::Vec(before.bias_ih + want.d_params.bias_ih) : before.bias_ih,
                1e-9, "d_bias_ih");
    expect_nmse(d_params.bias_hh.get(),
                c.biases ? ref::Vec(before.bias_hh + want.d_params.bias_hh) : before.bias_hh,
                1e-9, "d_bias_hh");
  }
}

TEST(Gru, ReferenceBackwardMatchesFiniteDifferences) {
  // Lengths: full, partial, empty and clamped from beyond T.
  const int B = 4, T = 4, I = 3, H = 2;
  const std::vector<int> lengths = {4, 2, 0, 6};
  for (bool reverse : {false, true}) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("reverse=" + std::to_string(reverse) + " seed=" + std::to_string(seed));
    const ref::Mat x = random_mat(B * T, I, seed), h = random_mat(B, H, seed + 1);
    const ref::GruParams p = random_params(I, H, true, seed + 2);
    const ref::Mat g_out = random_mat(B * T, H, seed + 3), g_final = random_mat(B, H, seed + 4);
    const auto grads = ref::gru_backward(g_out, g_final, x, lengths, h, p, reverse);
    auto loss = [&](const ref::Mat& xi, const ref::Mat& hi, const ref::GruParams& pi) {
      const auto f = ref::gru_forward(xi, lengths, hi, pi, reverse);
      return flat(f.out).dot(flat(g_out)) + flat(f.final).dot(flat(g_final));
    };
    expect_gradient([&](const ref::Vec& v) { return loss(as_mat(v, B * T, I), h, p); }, flat(x),
                    flat(grads.d_in), 1e-6, "d_in");
    expect_gradient([&](const ref::Vec& v) { return loss(x, as_mat(v, B, H), p); }, flat(h),
                    flat(grads.d_h0), 1e-6, "d_h0");
    auto with = [&](auto change) {
      return [&, change](const ref::Vec& v) {
        ref::GruParams q = p;
        change(q, v);
        return loss(x, h, q);
      };
    };
    expect_gradient(with([&](ref::GruParams& q, const ref::Vec& v) { q.weight_ih = as_mat(v, 3 * H, I); }),
                    flat(p.weight_ih), flat(grads.d_params.weight_ih), 1e-6, "d_weight_ih");
    expect_gradient(with([&](ref::GruParams& q, const ref::Vec& v) { q.weight_hh = as_mat(v, 3 * H, H); }),
                    flat(p.weight_hh), flat(grads.d_params.weight_hh), 1e-6, "d_weight_hh");
    expect_gradient(with([](ref::GruParams& q, const ref::Vec& v) { q.bias_ih = v; }), p.bias_ih,
                    grads.d_params.bias_ih, 1e-6, "d_bias_ih");
    expect_gradient(with([](ref::GruParams& q, const ref::Vec& v) { q.bias_hh = v; }), p.bias_hh,
                    grads.d_params.bias_hh, 1e-6, "d_bias_hh");
  }
}

TEST(Gru, ReferenceFollowsPackedSequences) {
  // A sample's states depend only on its valid frames, and the reverse direction's state at its
  // last valid frame is one step from h0, whatever the padding holds.
  const int B = 2, T = 5, I = 3, H = 4;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::GruParams p = random_params(I, H, true, seed);
  const ref::Mat h = random_mat(B, H, seed + 1);
  ref::Mat x = random_mat(B * T, I, seed + 2);
  const std::vector<int> lengths = {5, 3};
  const auto a = ref::gru_forward(x, lengths, h, p, true);
  x.row(1 * T + 3) *= 7.0;  // padding of sample 1
  x.row(1 * T + 4) *= -3.0;
  const auto b = ref::gru_forward(x, lengths, h, p, true);
  EXPECT_EQ(a.out, b.out);
  EXPECT_EQ(a.final, b.final);
  EXPECT_TRUE(b.out.row(1 * T + 3).isZero() && b.out.row(1 * T + 4).isZero());
  const auto one = ref::gru_forward(x.middleRows(1 * T + 2, 1), {1}, h.row(1), p, false);
  EXPECT_LT((one.final - b.out.row(1 * T + 2)).norm(), 1e-15);
  EXPECT_LT((b.final.row(1) - b.out.row(1 * T + 0)).norm(), 1e-15);
}

TEST(Gru, WrongShapesAreClearErrors) {
  const ops::GruShape shape{2, 3, 4, 5, false};
  Guarded in({2, 3, 4}, "in"), len({2}, "lengths", DType::i32), h0({2, 5}, "h0"),
      out({2, 3, 5}, "out"), final({2, 5}, "final"), gates({2, 3, 20}, "gates"),
      workspace({int64_t(ops::gru_workspace_size(shape))}, "workspace"),
      w_ih({15, 4}, "weight_ih"), w_hh({15, 5}, "weight_hh"), bad_w({15, 4}, "bad_weight_hh"),
      bad_len({2}, "float_lengths"), small({10}, "small_workspace");
  const ops::GruParams p{w_ih, w_hh, Tensor(), Tensor()};
  auto forward = [&](const Tensor& lengths, const Tensor& ws, const ops::GruParams& params) {
    return [&, lengths, ws, params] {
      ops::gru_forward(ctx(), shape, out, final, gates, ws, in, lengths, h0, params);
    };
  };
  expect_error_naming(forward(bad_len, workspace, p), "float_lengths");
  expect_error_naming(forward(len, small, p), "small_workspace");
  expect_error_naming(forward(len, workspace, {w_ih, bad_w, Tensor(), Tensor()}), "bad_weight_hh");
  expect_error_naming([&] {
    ops::gru_forward(ctx(), {2, 3, 4, 6, false}, out, final, gates, workspace, in, len, h0, p);
  }, "h0");
}

}  // namespace
}  // namespace coamd::test
