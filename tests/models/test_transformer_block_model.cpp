// models::transformer_block (one DiT adaLN-Zero block with separate Q, K, V, O projections) against
// a double reference composed of the ref:: functions: forward output, d_x, d_c and every parameter
// gradient (accumulated onto what the store held; the key bias, whose true gradient is zero, by
// magnitude), with and without attention dropout. The composed reference backward is itself
// checked by finite differences.
#include <cmath>
#include <limits>
#include <vector>

#include "models/transformer_block.h"
#include "op_test.h"
#include "ops/activation.h"
#include "ops/attention.h"
#include "ref/activation.h"
#include "ref/attention.h"
#include "ref/layernorm.h"
#include "ref/linear.h"
#include "ref/modulate.h"

namespace coamd::test {
namespace {

using models::TransformerBlockConfig;
using ops::Activation;

const std::string kPrefix = "block.";

struct Case {
  int batch, length;
  TransformerBlockConfig config;
  std::vector<int> lengths;
  int64_t rows() const { return int64_t{batch} * length; }
  int C() const { return config.width; }
  ops::AttentionShape attention() const {
    return {batch, length, config.heads, config.head_dim(), 0};
  }
};

ParamStore make_store(const Case& t) {
  ParamStore store;
  models::transformer_block_declare(store, kPrefix, t.config);
  return store;
}

// Double reference of one block; loss = <block(x, c), G>.
struct RefBlock {
  const Case& t;
  const ParamStore& store;
  uint64_t seed;

  ref::Vec vec(const ref::Vec& P, const std::string& name) const {
    const auto& e = store.entries()[store.index_of(kPrefix + name)];
    return P.segment(e.offset, shape_numel(e.shape));
  }
  ref::Mat mat(const ref::Vec& P, const std::string& name) const {
    const auto& e = store.entries()[store.index_of(kPrefix + name)];
    return as_mat(vec(P, name), e.shape[0], e.shape[1]);
  }
  void add(ref::Vec& grads, const std::string& name, const ref::Mat& g) const {
    grads.segment(store.entries()[store.index_of(kPrefix + name)].offset, g.size()) += flat(g);
  }
  ref::Mat chunk(const ref::Mat& A, int j) const { return A.middleCols(int64_t{j} * t.C(), t.C()); }

  struct Result {
    double loss;
    ref::Mat y, d_x, d_c;
    ref::Vec grads;
  };

  Result run(const ref::Vec& P, const ref::Mat& x, const ref::Mat& c, const ref::Mat& G,
             bool backward) const {
    const double eps = t.config.eps;
    const ref::Mat s = as_mat(ref::activation_forward(Activation::silu, flat(c)), t.batch, t.C());
    const ref::Mat A = ref::linear_forward(s, mat(P, "adaln.weight"), vec(P, "adaln.bias"));
    const auto n1 = ref::layernorm_forward(x, ref::Vec(), ref::Vec(), eps);
    const ref::Mat h1 = ref::modulate_forward(n1.out, chunk(A, 0), chunk(A, 1));
    const ref::Mat q = ref::linear_forward(h1, mat(P, "q.weight"), vec(P, "q.bias"));
    const ref::Mat k = ref::linear_forward(h1, mat(P, "k.weight"), vec(P, "k.bias"));
    const ref::Mat v = ref::linear_forward(h1, mat(P, "v.weight"), vec(P, "v.bias"));
    const ref::Mat drop = t.config.attention_dropout > 0
                              ? ref::attention_dropout_scale(t.attention(),
                                                             t.config.attention_dropout, seed, 0)
                              : ref::Mat();
    const auto at = ref::attention_forward(t.attention(), q, k, v, t.lengths, drop);
    const ref::Mat o = ref::linear_forward(at.out, mat(P, "out.weight"), vec(P, "out.bias"));
    const ref::Mat x1 = ref::gate_residual_forward(x, o, chunk(A, 2));
    const auto n2 = ref::layernorm_forward(x1, ref::Vec(), ref::Vec(), eps);
    const ref::Mat h2 = ref::modulate_forward(n2.out, chunk(A, 3), chunk(A, 4));
    const ref::Mat f1 = ref::linear_forward(h2, mat(P, "fc1.weight"), vec(P, "fc1.bias"));
    const ref::Mat g1 =
        as_mat(ref::activation_forward(Activation::gelu, flat(f1)), t.rows(), t.config.ffn);
    const ref::Mat f2 = ref::linear_forward(g1, mat(P, "fc2.weight"), vec(P, "fc2.bias"));
    Result r{0, ref::gate_residual_forward(x1, f2, chunk(A, 5)), {}, {}, {}};
    r.loss = flat(r.y).dot(flat(G));
    if (!backward) return r;

    r.grads = ref::Vec::Zero(P.size());
    const auto gm = ref::gate_residual_backward(G, f2, chunk(A, 5));
    const auto l2 = ref::linear_backward(gm.d_x, g1, mat(P, "fc2.weight"));
    const ref::Vec d_f1 = ref::activation_backward(Activation::gelu, flat(l2.d_in), flat(f1));
    const auto l1 = ref::linear_backward(as_mat(d_f1, t.rows(), t.config.ffn), h2,
                                         mat(P, "fc1.weight"));
    const auto m2 = ref::modulate_backward(l1.d_in, n2.out, chunk(A, 4));
    const ref::Mat d_x1 =
        G + ref::layernorm_backward(m2.d_x, x1, n2.mean, n2.rstd, ref::Vec()).d_in;
    const auto ga = ref::gate_residual_backward(d_x1, o, chunk(A, 2));
    const auto lo = ref::linear_backward(ga.d_x, at.out, mat(P, "out.weight"));
    const auto ab = ref::attention_backward(t.attention(), lo.d_in, q, k, v, at.probs, drop);
    const auto lq = ref::linear_backward(ab.d_q, h1, mat(P, "q.weight"));
    const auto lk = ref::linear_backward(ab.d_k, h1, mat(P, "k.weight"));
    const auto lv = ref::linear_backward(ab.d_v, h1, mat(P, "v.weight"));
    const auto m1 = ref::modulate_backward(lq.d_in + lk.d_in + lv.d_in, n1.out, chunk(A, 1));
    r.d_x = d_x1 + ref::layernorm_backward(m1.d_x, x, n1.mean, n1.rstd, ref::Vec()).d_in;
    ref::Mat d_A(t.batch, 6 * t.C());
    d_A << m1.d_shift, m1.d_scale, ga.d_gate, m2.d_shift, m2.d_scale, gm.d_gate;
    const auto la = ref::linear_backward(d_A, s, mat(P, "adaln.weight"));
    r.d_c = as_mat(ref::activation_backward(Activation::silu, flat(la.d_in), flat(c)), t.batch,
                   t.C());
    const std::pair<const char*, const ref::LinearGrads*> linears[] = {
        {"adaln", &la}, {"q", &lq}, {"k", &lk}, {"v", &lv}, {"out", &lo}, {"fc1", &l1}, {"fc2", &l2}};
    for (const auto& [name, lg] : linears) {
      add(r.grads, std::string(name) + ".weight", lg->d_weight);
      add(r.grads, std::string(name) + ".bias", lg->d_bias);
    }
    return r;
  }
};

// Uniform weights of Xavier-like scale so activations stay of order one; the adaLN output is not
// zero (unlike the model's init), so every path carries gradient.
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

std::vector<float> to_float(const ref::Vec& v) { return std::vector<float>(v.data(), v.data() + v.size()); }

TEST(TransformerBlockModel, ReferenceBackwardMatchesFiniteDifferences) {
  for (float dropout : {0.0f, 0.3f}) {
    const Case t{2, 3, {4, 2, 8, dropout}, {3, 2}};
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " dropout=" + std::to_string(dropout));
    const ParamStore store = make_store(t);
    const RefBlock block{t, store, seed};
    const ref::Vec P = random_params(store, seed);
    const ref::Mat x = random_mat(t.rows(), t.C(), seed + 100), c = random_mat(t.batch, t.C(), seed + 101);
    const ref::Mat G = random_mat(t.rows(), t.C(), seed + 102);
    const auto r = block.run(P, x, c, G, true);
    expect_gradient([&](const ref::Vec& v) { return block.run(v, x, c, G, false).loss; }, P,
                    r.grads, 1e-6, "parameters");
    expect_gradient(
        [&](const ref::Vec& v) { return block.run(P, as_mat(v, t.rows(), t.C()), c, G, false).loss; },
        flat(x), flat(r.d_x), 1e-6, "d_x");
    expect_gradient(
        [&](const ref::Vec& v) { return block.run(P, x, as_mat(v, t.batch, t.C()), G, false).loss; },
        flat(c), flat(r.d_c), 1e-6, "d_c");
  }
}

// NMSE bounds: float32 device against double, through two LayerNorms, attention and the MLP.
TEST(TransformerBlockModel, DeviceForwardAndBackwardMatchReference) {
  const Case cases[] = {{2, 17, {32, 2, 64, 0.0f}, {17, 9}},
                        {3, 5, {15, 3, 24, 0.2f}, {5, 1, 0}},
                        {1, 65, {64, 4, 256, 0.0f}, {63}}};
  for (const Case& t : cases) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " B=" + std::to_string(t.batch) +
                 " L=" + std::to_string(t.length) + " W=" + std::to_string(t.C()));
    ParamStore store = make_store(t);
    store.allocate(ctx());
    const ref::Vec P = random_params(store, seed);
    const ref::Mat x = random_mat(t.rows(), t.C(), seed + 100), c = random_mat(t.batch, t.C(), seed + 101);
    const ref::Mat G = random_mat(t.rows(), t.C(), seed + 102);
    const ref::Vec grads0 = random_vec(int64_t(store.size()), seed + 103);
    upload(ctx(), store.flat_params(), to_float(P));
    upload(ctx(), store.flat_grads(), to_float(grads0));

    Guarded gx({t.batch, t.length, t.C()}, "x"), gc({t.batch, t.C()}, "c"),
        gG({t.batch, t.length, t.C()}, "d_y"), d_x({t.batch, t.length, t.C()}, "d_x"),
        d_c({t.batch, t.C()}, "d_c"), len({t.batch}, "lengths", DType::i32);
    gx.set(x);
    gc.set(c);
    gG.set(G);
    len.set_i32(t.lengths);
    Arena arena(ctx(),
                models::transformer_block_acts_size(t.config, t.batch, t.length) +
                    models::transformer_block_scratch_size(t.config, t.batch, t.length),
                "block test");
    const auto acts = models::transformer_block_acts(arena, t.config, t.batch, t.length);
    const auto scratch = models::transformer_block_scratch(arena, t.config, t.batch, t.length);
    fill(ctx(), acts.out, std::numeric_limits<float>::quiet_NaN());
    const auto params = models::transformer_block_params(store, kPrefix, false);
    const auto grads = models::transformer_block_params(store, kPrefix, true);
    models::transformer_block_forward(ctx(), t.config, acts, params, gx, gc, len, seed);
    models::transformer_block_backward(ctx(), t.config, d_x, d_c, grads, scratch, gG, acts, params,
                                       gx, gc, len, seed);

    const RefBlock block{t, store, seed};
    const auto want = block.run(P, x, c, G, true);
    const std::vector<float> y = download(ctx(), acts.out);
    expect_nmse(Eigen::Map<const Eigen::VectorXf>(y.data(), y.size()).cast<double>(), flat(want.y),
                1e-10, "y");
    expect_nmse(d_x.get_mat(t.rows(), t.C()), want.d_x, 1e-8, "d_x");
    expect_nmse(d_c.get_mat(t.batch, t.C()), want.d_c, 1e-8, "d_c");
    const std::vector<float> g = download(ctx(), store.flat_grads());
    for (const auto& e : store.entries()) {
      const int64_t n = shape_numel(e.shape);
      ref::Vec got(n);
      for (int64_t j = 0; j < n; ++j) got[j] = g[e.offset + j] - grads0[e.offset + j];
      if (e.name != kPrefix + "k.bias") {
        expect_nmse(got, want.grads.segment(e.offset, n), 1e-8, "gradient of " + e.name);
        continue;
      }
      // Softmax ignores a shift shared by all keys of a row, so the key bias's gradient is zero
      // (rounding noise on both sides); it must be small against the key weight's.
      const auto& kw = store.entries()[store.index_of(kPrefix + "k.weight")];
      EXPECT_LE(got.norm(), 1e-4 * want.grads.segment(kw.offset, shape_numel(kw.shape)).norm())
          << "gradient of " << e.name;
    }
  }
}

TEST(TransformerBlockModel, RejectsBadConfigAndShapes) {
  ParamStore store;
  EXPECT_THROW(models::transformer_block_declare(store, kPrefix, {30, 4, 64}), Error);
  const TransformerBlockConfig config{8, 2, 16};
  Arena arena(ctx(), models::transformer_block_acts_size(config, 2, 3), "reject test");
  const auto acts = models::transformer_block_acts(arena, config, 2, 3);
  models::transformer_block_declare(store, kPrefix, config);
  store.allocate(ctx());
  const Tensor wrong = make_tensor(ctx(), {2, 4, 8}, "x"), c = make_tensor(ctx(), {2, 8}, "c");
  const Tensor len = make_tensor(ctx(), {2}, "lengths", DType::i32);
  EXPECT_THROW(models::transformer_block_forward(ctx(), config, acts,
                                                 models::transformer_block_params(store, kPrefix, false),
                                                 wrong, c, len, 0),
               Error);
}

}  // namespace
}  // namespace coamd::test
