// A two-layer pre-norm DiT-style block stack (model-spec section 3: adaLN from SiLU(c), LN without
// affine, multi-head attention with a key-padding mask and attention dropout, GELU MLP, gated
// residuals), forward and backward end to end on the device, against a double reference composed
// of the ref:: functions. Checks the gradient of the input, of the conditioning and of every
// parameter. Q, K and V are one fused [3C, C] projection (the same maths as three Linear layers),
// read and written in place through attention's qkv_stride; the six adaLN chunks are read and
// written in place through modulate's cond_stride.
#include <cmath>
#include <vector>

#include "op_test.h"
#include "ops/activation.h"
#include "ops/attention.h"
#include "ops/elementwise.h"
#include "ops/layernorm.h"
#include "ops/linear.h"
#include "ops/modulate.h"
#include "ref/activation.h"
#include "ref/attention.h"
#include "ref/layernorm.h"
#include "ref/linear.h"
#include "ref/modulate.h"
#include "runtime/tensor.h"

namespace coamd::test {
namespace {

using ops::Activation;

constexpr float kEps = 1e-6f;
constexpr float kDropout = 0.2f;

struct Dims {
  int B, L, H, Dh, F, layers;
  int C() const { return H * Dh; }
  int64_t rows() const { return int64_t{B} * L; }
  ops::AttentionShape attention() const { return {B, L, H, Dh, 3 * C()}; }
};

// Parameters of one block, in ParamStore order; chunk order of the adaLN output:
// shift_a, scale_a, gate_a, shift_m, scale_m, gate_m.
enum Param { ada_w, ada_b, qkv_w, qkv_b, out_w, out_b, fc1_w, fc1_b, fc2_w, fc2_b, kParams };
const char* const kParamNames[kParams] = {"adaln.weight", "adaln.bias", "qkv.weight", "qkv.bias",
                                          "out.weight",   "out.bias",   "fc1.weight", "fc1.bias",
                                          "fc2.weight",   "fc2.bias"};

ParamStore make_store(const Dims& d) {
  const int64_t C = d.C(), F = d.F;
  const Shape shapes[kParams] = {{6 * C, C}, {6 * C}, {3 * C, C}, {3 * C}, {C, C},
                                 {C},        {F, C},  {F},        {C, F},  {C}};
  ParamStore store;
  for (int l = 0; l < d.layers; ++l)
    for (int p = 0; p < kParams; ++p)
      store.add("block" + std::to_string(l) + "." + kParamNames[p], shapes[p]);
  return store;
}

uint64_t dropout_seed(uint64_t seed, int layer) { return seed * 31 + layer; }

// ------------------------------------------------------------------------------------------------
// Double reference.

struct RefModel {
  const Dims& d;
  const ParamStore& store;
  const std::vector<int>& lengths;
  uint64_t seed;

  size_t index(int layer, Param p) const { return size_t(layer) * kParams + p; }
  ref::Mat mat(const ref::Vec& flat_params, int layer, Param p) const {
    const auto& e = store.entries()[index(layer, p)];
    return as_mat(flat_params.segment(e.offset, shape_numel(e.shape)), e.shape[0], e.shape[1]);
  }
  ref::Vec vec(const ref::Vec& flat_params, int layer, Param p) const {
    const auto& e = store.entries()[index(layer, p)];
    return flat_params.segment(e.offset, shape_numel(e.shape));
  }
  void add_grad(ref::Vec& grads, int layer, Param p, const ref::Vec& g) const {
    grads.segment(store.entries()[index(layer, p)].offset, g.size()) += g;
  }

  struct Block {
    ref::Mat x, A, ln1, h1, q, k, v, att, probs, o, x1, ln2, h2, f1, g1, f2, drop;
    ref::Vec mean1, rstd1, mean2, rstd2;
  };

  ref::Mat chunk(const ref::Mat& A, int j) const { return A.middleCols(int64_t{j} * d.C(), d.C()); }

  ref::Mat block_forward(Block& b, const ref::Vec& P, int l, const ref::Mat& x,
                         const ref::Mat& s) const {
    const int C = d.C();
    b.x = x;
    b.A = ref::linear_forward(s, mat(P, l, ada_w), vec(P, l, ada_b));
    const auto n1 = ref::layernorm_forward(x, ref::Vec(), ref::Vec(), kEps);
    b.ln1 = n1.out, b.mean1 = n1.mean, b.rstd1 = n1.rstd;
    b.h1 = ref::modulate_forward(b.ln1, chunk(b.A, 0), chunk(b.A, 1));
    const ref::Mat qkv = ref::linear_forward(b.h1, mat(P, l, qkv_w), vec(P, l, qkv_b));
    b.q = qkv.leftCols(C), b.k = qkv.middleCols(C, C), b.v = qkv.rightCols(C);
    b.drop = ref::attention_dropout_scale(d.attention(), kDropout, dropout_seed(seed, l), 0);
    const auto a = ref::attention_forward(d.attention(), b.q, b.k, b.v, lengths, b.drop);
    b.att = a.out, b.probs = a.probs;
    b.o = ref::linear_forward(b.att, mat(P, l, out_w), vec(P, l, out_b));
    b.x1 = ref::gate_residual_forward(x, b.o, chunk(b.A, 2));
    const auto n2 = ref::layernorm_forward(b.x1, ref::Vec(), ref::Vec(), kEps);
    b.ln2 = n2.out, b.mean2 = n2.mean, b.rstd2 = n2.rstd;
    b.h2 = ref::modulate_forward(b.ln2, chunk(b.A, 3), chunk(b.A, 4));
    b.f1 = ref::linear_forward(b.h2, mat(P, l, fc1_w), vec(P, l, fc1_b));
    b.g1 = as_mat(ref::activation_forward(Activation::gelu, flat(b.f1)), d.rows(), d.F);
    b.f2 = ref::linear_forward(b.g1, mat(P, l, fc2_w), vec(P, l, fc2_b));
    return ref::gate_residual_forward(b.x1, b.f2, chunk(b.A, 5));
  }

  // Returns d_x; adds the parameter gradients to `grads` and the conditioning gradient to d_s.
  ref::Mat block_backward(const Block& b, const ref::Vec& P, int l, const ref::Mat& dy,
                          const ref::Mat& s, ref::Vec& grads, ref::Mat& d_s) const {
    const auto gm = ref::gate_residual_backward(dy, b.f2, chunk(b.A, 5));
    const auto l2 = ref::linear_backward(gm.d_x, b.g1, mat(P, l, fc2_w));
    const ref::Vec d_f1 = ref::activation_backward(Activation::gelu, flat(l2.d_in), flat(b.f1));
    const auto l1 = ref::linear_backward(as_mat(d_f1, d.rows(), d.F), b.h2, mat(P, l, fc1_w));
    const auto m2 = ref::modulate_backward(l1.d_in, b.ln2, chunk(b.A, 4));
    const auto n2 = ref::layernorm_backward(m2.d_x, b.x1, b.mean2, b.rstd2, ref::Vec());
    const ref::Mat d_x1 = dy + n2.d_in;
    const auto ga = ref::gate_residual_backward(d_x1, b.o, chunk(b.A, 2));
    const auto lo = ref::linear_backward(ga.d_x, b.att, mat(P, l, out_w));
    const auto at = ref::attention_backward(d.attention(), lo.d_in, b.q, b.k, b.v, b.probs, b.drop);
    ref::Mat d_qkv(d.rows(), 3 * d.C());
    d_qkv << at.d_q, at.d_k, at.d_v;
    const auto lq = ref::linear_backward(d_qkv, b.h1, mat(P, l, qkv_w));
    const auto m1 = ref::modulate_backward(lq.d_in, b.ln1, chunk(b.A, 1));
    const auto n1 = ref::layernorm_backward(m1.d_x, b.x, b.mean1, b.rstd1, ref::Vec());
    ref::Mat d_A(d.B, 6 * d.C());
    d_A << m1.d_shift, m1.d_scale, ga.d_gate, m2.d_shift, m2.d_scale, gm.d_gate;
    const auto la = ref::linear_backward(d_A, s, mat(P, l, ada_w));
    d_s += la.d_in;
    const std::pair<Param, const ref::Mat*> weights[] = {{ada_w, &la.d_weight},
                                                         {qkv_w, &lq.d_weight},
                                                         {out_w, &lo.d_weight},
                                                         {fc1_w, &l1.d_weight},
                                                         {fc2_w, &l2.d_weight}};
    for (const auto& [p, g] : weights) add_grad(grads, l, p, flat(*g));
    const std::pair<Param, const ref::Vec*> biases[] = {{ada_b, &la.d_bias},
                                                        {qkv_b, &lq.d_bias},
                                                        {out_b, &lo.d_bias},
                                                        {fc1_b, &l1.d_bias},
                                                        {fc2_b, &l2.d_bias}};
    for (const auto& [p, g] : biases) add_grad(grads, l, p, *g);
    return d_x1 + n1.d_in;
  }

  struct Result {
    double loss;
    ref::Mat y, d_x, d_c;
    ref::Vec grads;
  };

  // loss = <stack(x, c), G>.
  Result run(const ref::Vec& P, const ref::Mat& x, const ref::Mat& c, const ref::Mat& G,
             bool backward) const {
    const ref::Mat s = as_mat(ref::activation_forward(Activation::silu, flat(c)), d.B, d.C());
    std::vector<Block> blocks(d.layers);
    ref::Mat h = x;
    for (int l = 0; l < d.layers; ++l) h = block_forward(blocks[l], P, l, h, s);
    Result r{flat(h).dot(flat(G)), h, {}, {}, {}};
    if (!backward) return r;
    r.grads = ref::Vec::Zero(P.size());
    ref::Mat d_s = ref::Mat::Zero(d.B, d.C()), dy = G;
    for (int l = d.layers - 1; l >= 0; --l)
      dy = block_backward(blocks[l], P, l, dy, s, r.grads, d_s);
    r.d_x = dy;
    r.d_c = as_mat(ref::activation_backward(Activation::silu, flat(d_s), flat(c)), d.B, d.C());
    return r;
  }
};

// ------------------------------------------------------------------------------------------------
// Device.

struct DeviceBlock {
  Tensor A, mean1, rstd1, ln1, h1, qkv, att, probs, o, x1, mean2, rstd2, ln2, h2, f1, g1, out;
  Tensor f2;
};

class DeviceModel {
 public:
  DeviceModel(const Dims& d, ParamStore& store, const Tensor& lengths, uint64_t seed)
      : d_(d), store_(store), lengths_(lengths), seed_(seed) {
    workspace_ =
        make_tensor(ctx(), {int64_t(ops::attention_workspace_size(d.attention(), kDropout))},
                    "attention workspace");
    const int64_t C = d.C();
    const Shape tokens{d.B, d.L, C}, stats{d.rows()}, hidden{d.B, d.L, d.F};
    for (int l = 0; l < d.layers; ++l) {
      DeviceBlock b;
      b.A = make_tensor(ctx(), {d.B, 6 * C}, "adaln");
      b.mean1 = make_tensor(ctx(), stats, "mean1");
      b.rstd1 = make_tensor(ctx(), stats, "rstd1");
      b.mean2 = make_tensor(ctx(), stats, "mean2");
      b.rstd2 = make_tensor(ctx(), stats, "rstd2");
      for (Tensor* t : {&b.ln1, &b.h1, &b.att, &b.o, &b.x1, &b.ln2, &b.h2, &b.f2, &b.out})
        *t = make_tensor(ctx(), tokens, "tokens");
      b.qkv = make_tensor(ctx(), {d.B, d.L, 3 * C}, "qkv");
      b.probs = make_tensor(ctx(), {d.B, d.H, d.L, d.L}, "probs");
      b.f1 = make_tensor(ctx(), hidden, "f1");
      b.g1 = make_tensor(ctx(), hidden, "g1");
      blocks_.push_back(b);
    }
    s_ = make_tensor(ctx(), {d.B, C}, "silu(c)");
  }

  Tensor param(int l, Param p) const { return store_.param(size_t(l) * kParams + p); }
  Tensor grad(int l, Param p) const { return store_.grad(size_t(l) * kParams + p); }
  Tensor chunk(const Tensor& A, int j) const {
    return A.view(size_t(j) * d_.C(), {d_.B, d_.C()}, "adaln chunk " + std::to_string(j));
  }
  Tensor qkv_part(const Tensor& qkv, int j) const {
    return qkv.view(size_t(j) * d_.C(), {d_.B, d_.L, d_.C()}, "qkv part " + std::to_string(j));
  }
  int64_t stride() const { return 6 * d_.C(); }

  const Tensor& forward(const Tensor& x, const Tensor& c) {
    ops::activation_forward(ctx(), Activation::silu, s_, c);
    const Tensor* h = &x;
    for (int l = 0; l < d_.layers; ++l) {
      DeviceBlock& b = blocks_[l];
      ops::linear_forward(ctx(), b.A, s_, param(l, ada_w), param(l, ada_b));
      ops::layernorm_forward(ctx(), b.ln1, b.mean1, b.rstd1, *h, Tensor(), Tensor(), kEps);
      ops::modulate_forward(ctx(), b.h1, b.ln1, chunk(b.A, 0), chunk(b.A, 1), stride());
      ops::linear_forward(ctx(), b.qkv, b.h1, param(l, qkv_w), param(l, qkv_b));
      ops::attention_forward(ctx(), d_.attention(), b.att, b.probs, workspace_, qkv_part(b.qkv, 0),
                             qkv_part(b.qkv, 1), qkv_part(b.qkv, 2), lengths_, kDropout,
                             dropout_seed(seed_, l));
      ops::linear_forward(ctx(), b.o, b.att, param(l, out_w), param(l, out_b));
      copy(ctx(), b.x1, *h);
      ops::gate_residual_forward(ctx(), b.x1, b.o, chunk(b.A, 2), stride());
      ops::layernorm_forward(ctx(), b.ln2, b.mean2, b.rstd2, b.x1, Tensor(), Tensor(), kEps);
      ops::modulate_forward(ctx(), b.h2, b.ln2, chunk(b.A, 3), chunk(b.A, 4), stride());
      ops::linear_forward(ctx(), b.f1, b.h2, param(l, fc1_w), param(l, fc1_b));
      ops::activation_forward(ctx(), Activation::gelu, b.g1, b.f1);
      ops::linear_forward(ctx(), b.f2, b.g1, param(l, fc2_w), param(l, fc2_b));
      copy(ctx(), b.out, b.x1);
      ops::gate_residual_forward(ctx(), b.out, b.f2, chunk(b.A, 5), stride());
      h = &b.out;
    }
    return *h;
  }

  // Parameter gradients accumulate into the store; d_x and d_c are overwritten.
  void backward(const Tensor& d_x, const Tensor& d_c, const Tensor& d_y, const Tensor& x,
                const Tensor& c) {
    const int64_t C = d_.C();
    const Shape tokens{d_.B, d_.L, C}, hidden{d_.B, d_.L, d_.F};
    const Tensor d_f2 = make_tensor(ctx(), tokens, "d_f2"),
                 d_g1 = make_tensor(ctx(), hidden, "d_g1"),
                 d_f1 = make_tensor(ctx(), hidden, "d_f1"), d_h = make_tensor(ctx(), tokens, "d_h"),
                 d_ln = make_tensor(ctx(), tokens, "d_ln"),
                 d_x1 = make_tensor(ctx(), tokens, "d_x1"), d_o = make_tensor(ctx(), tokens, "d_o"),
                 d_att = make_tensor(ctx(), tokens, "d_att"),
                 d_qkv = make_tensor(ctx(), {d_.B, d_.L, 3 * C}, "d_qkv"),
                 d_A = make_tensor(ctx(), {d_.B, 6 * C}, "d_adaln"),
                 d_s_layer = make_tensor(ctx(), {d_.B, C}, "d_s layer"),
                 d_s = make_tensor(ctx(), {d_.B, C}, "d_s");
    // Block inputs' gradients alternate between two buffers; the first block writes d_x.
    const Tensor spare[2] = {make_tensor(ctx(), tokens, "d_block a"),
                             make_tensor(ctx(), tokens, "d_block b")};
    fill(ctx(), d_s, 0.0f);
    const Tensor* dy = &d_y;
    for (int l = d_.layers - 1; l >= 0; --l) {
      const DeviceBlock& b = blocks_[l];
      const Tensor& block_in = l == 0 ? x : blocks_[l - 1].out;
      const Tensor& d_in = l == 0 ? d_x : spare[l % 2];
      ops::gate_residual_backward(ctx(), d_f2, chunk(d_A, 5), *dy, b.f2, chunk(b.A, 5), stride());
      ops::linear_backward(ctx(), d_g1, grad(l, fc2_w), grad(l, fc2_b), d_f2, b.g1,
                           param(l, fc2_w));
      ops::activation_backward(ctx(), Activation::gelu, d_f1, d_g1, b.f1);
      ops::linear_backward(ctx(), d_h, grad(l, fc1_w), grad(l, fc1_b), d_f1, b.h2, param(l, fc1_w));
      ops::modulate_backward(ctx(), d_ln, chunk(d_A, 3), chunk(d_A, 4), d_h, b.ln2, chunk(b.A, 4),
                             stride());
      ops::layernorm_backward(ctx(), d_x1, Tensor(), Tensor(), d_ln, b.x1, b.mean2, b.rstd2,
                              Tensor());
      ops::axpy(ctx(), d_x1, *dy, 1.0f);
      ops::gate_residual_backward(ctx(), d_o, chunk(d_A, 2), d_x1, b.o, chunk(b.A, 2), stride());
      ops::linear_backward(ctx(), d_att, grad(l, out_w), grad(l, out_b), d_o, b.att,
                           param(l, out_w));
      ops::attention_backward(ctx(), d_.attention(), qkv_part(d_qkv, 0), qkv_part(d_qkv, 1),
                              qkv_part(d_qkv, 2), workspace_, d_att, qkv_part(b.qkv, 0),
                              qkv_part(b.qkv, 1), qkv_part(b.qkv, 2), b.probs, lengths_, kDropout,
                              dropout_seed(seed_, l));
      ops::linear_backward(ctx(), d_h, grad(l, qkv_w), grad(l, qkv_b), d_qkv, b.h1,
                           param(l, qkv_w));
      ops::modulate_backward(ctx(), d_ln, chunk(d_A, 0), chunk(d_A, 1), d_h, b.ln1, chunk(b.A, 1),
                             stride());
      ops::layernorm_backward(ctx(), d_in, Tensor(), Tensor(), d_ln, block_in, b.mean1, b.rstd1,
                              Tensor());
      ops::axpy(ctx(), d_in, d_x1, 1.0f);
      ops::linear_backward(ctx(), d_s_layer, grad(l, ada_w), grad(l, ada_b), d_A, s_,
                           param(l, ada_w));
      ops::axpy(ctx(), d_s, d_s_layer, 1.0f);
      dy = &d_in;
    }
    ops::activation_backward(ctx(), Activation::silu, d_c, d_s, c);
  }

 private:
  const Dims& d_;
  ParamStore& store_;
  Tensor lengths_, workspace_, s_;
  uint64_t seed_;
  std::vector<DeviceBlock> blocks_;
};

// Xavier-like uniform weights, so activations stay of order one through both blocks; gates and
// the adaLN output are not zero (unlike the model's init), so every path carries gradient.
ref::Vec random_params(const ParamStore& store, uint64_t seed) {
  ref::Vec P = ref::Vec::Zero(int64_t(store.size()));
  for (size_t i = 0; i < store.entries().size(); ++i) {
    const auto& e = store.entries()[i];
    const double bound = e.shape.size() == 2 ? 1.5 / std::sqrt(double(e.shape[1])) : 0.3;
    P.segment(e.offset, shape_numel(e.shape)) =
        random_vec(shape_numel(e.shape), seed + i, -bound, bound);
  }
  return P;
}

TEST(TransformerBlock, ReferenceBackwardMatchesFiniteDifferences) {
  const Dims d{2, 3, 2, 2, 8, 2};
  const std::vector<int> lengths = {3, 2};
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ParamStore store = make_store(d);
  const RefModel model{d, store, lengths, seed};
  const ref::Vec P = random_params(store, seed);
  const ref::Mat x = random_mat(d.rows(), d.C(), seed + 100),
                 c = random_mat(d.B, d.C(), seed + 101);
  const ref::Mat G = random_mat(d.rows(), d.C(), seed + 102);
  const auto r = model.run(P, x, c, G, true);
  expect_gradient([&](const ref::Vec& v) { return model.run(v, x, c, G, false).loss; }, P, r.grads,
                  1e-6, "parameters");
  expect_gradient(
      [&](const ref::Vec& v) { return model.run(P, as_mat(v, d.rows(), d.C()), c, G, false).loss; },
      flat(x), flat(r.d_x), 1e-6, "d_x");
  expect_gradient(
      [&](const ref::Vec& v) { return model.run(P, x, as_mat(v, d.B, d.C()), G, false).loss; },
      flat(c), flat(r.d_c), 1e-6, "d_c");
}

TEST(TransformerBlock, DeviceForwardAndBackwardMatchReference) {
  const Dims d{2, 17, 2, 16, 64, 2};
  const std::vector<int> lengths = {17, 9};
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  ParamStore store = make_store(d);
  store.allocate(ctx());
  const ref::Vec P = random_params(store, seed);
  const ref::Mat x = random_mat(d.rows(), d.C(), seed + 100),
                 c = random_mat(d.B, d.C(), seed + 101);
  const ref::Mat G = random_mat(d.rows(), d.C(), seed + 102);
  // Gradients accumulate onto what the store holds already.
  const ref::Vec grads0 = random_vec(int64_t(store.size()), seed + 103);
  upload(ctx(), store.flat_params(), std::vector<float>(P.data(), P.data() + P.size()));
  upload(ctx(), store.flat_grads(),
         std::vector<float>(grads0.data(), grads0.data() + grads0.size()));

  Guarded gx({d.B, d.L, d.C()}, "x"), gc({d.B, d.C()}, "c"), gG({d.B, d.L, d.C()}, "d_y"),
      d_x({d.B, d.L, d.C()}, "d_x"), d_c({d.B, d.C()}, "d_c"), len({d.B}, "lengths", DType::i32);
  gx.set(x);
  gc.set(c);
  gG.set(G);
  len.set_i32(lengths);
  DeviceModel device(d, store, len, seed);
  const Tensor& y = device.forward(gx, gc);
  device.backward(d_x, d_c, gG, gx, gc);

  const RefModel model{d, store, lengths, seed};
  const auto want = model.run(P, x, c, G, true);
  const std::vector<float> y_host = download(ctx(), y);
  expect_nmse(Eigen::Map<const Eigen::VectorXf>(y_host.data(), y_host.size()).cast<double>(),
              flat(want.y), 1e-10, "y");
  expect_nmse(d_x.get_mat(d.rows(), d.C()), want.d_x, 1e-8, "d_x");
  expect_nmse(d_c.get_mat(d.B, d.C()), want.d_c, 1e-8, "d_c");
  const std::vector<float> g_host = download(ctx(), store.flat_grads());
  for (size_t i = 0; i < store.entries().size(); ++i) {
    const auto& e = store.entries()[i];
    const int64_t n = shape_numel(e.shape);
    ref::Vec got(n);
    for (int64_t j = 0; j < n; ++j) got[j] = g_host[e.offset + j] - grads0[e.offset + j];
    expect_nmse(got, want.grads.segment(e.offset, n), 1e-8, "gradient of " + e.name);
  }

  // No atomics anywhere: a second pass from the same state is bit-identical.
  const ref::Vec d_x_first = d_x.get();
  upload(ctx(), store.flat_grads(),
         std::vector<float>(grads0.data(), grads0.data() + grads0.size()));
  device.forward(gx, gc);
  device.backward(d_x, d_c, gG, gx, gc);
  EXPECT_TRUE(download(ctx(), store.flat_grads()) == g_host) << "parameter gradients differ";
  EXPECT_TRUE(d_x.get() == d_x_first) << "d_x differs";
}

}  // namespace
}  // namespace coamd::test
