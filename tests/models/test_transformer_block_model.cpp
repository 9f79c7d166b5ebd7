// models::transformer_block (one DiT adaLN-Zero block with separate Q, K, V, O projections) against
// its double twin ref::transformer_block, one block and a stack of two (layer 1's output feeds
// layer 2, the gradient flows back through both in one buffer): output, d_x, d_c and every
// parameter gradient (accumulated onto what the store held; the key bias, whose true gradient is
// zero, by magnitude), with and without attention and residual dropout, and a second pass
// bit-identical; residual dropout is a function of the seed and off at p = 0. The reference
// backward, one block and the stack, is itself checked by finite differences.
#include <cmath>
#include <limits>
#include <tuple>
#include <vector>

#include "models/transformer_block.h"
#include "model_test.h"
#include "op_test.h"
#include "ops/linear.h"
#include "ref/dropout.h"
#include "ref/transformer_block.h"

namespace coamd::test {
namespace {

using models::TransformerBlockConfig;

struct Case {
  int batch, length, layers;
  TransformerBlockConfig config;
  std::vector<int> lengths;
  int64_t rows() const { return int64_t{batch} * length; }
  int C() const { return config.width; }
};

std::string prefix(int layer) { return "block" + std::to_string(layer) + "."; }
// Each layer's dropouts draw from their own Philox streams.
uint64_t layer_seed(uint64_t seed, int layer) { return seed + uint64_t(layer); }

ParamStore make_store(const Case& t) {
  ParamStore store;
  for (int l = 0; l < t.layers; ++l) models::transformer_block_declare(store, prefix(l), t.config);
  return store;
}

const ParamStore::Entry& entry(const ParamStore& store, const std::string& name) {
  return store.entries()[store.index_of(name)];
}

// Layer l's parameters, read from the flat vector P laid out as `store`.
ref::TransformerBlockParams layer_params(const ParamStore& store, const ref::Vec& P, int l) {
  ref::TransformerBlockParams p;
  for (const auto& linear : ref::transformer_block_linears()) {
    const auto& w = entry(store, prefix(l) + linear.name + ".weight");
    const auto& b = entry(store, prefix(l) + linear.name + ".bias");
    p.*linear.weight = as_mat(P.segment(w.offset, shape_numel(w.shape)), w.shape[0], w.shape[1]);
    p.*linear.bias = P.segment(b.offset, shape_numel(b.shape));
  }
  return p;
}

void add_layer_grads(const ParamStore& store, int l, const ref::TransformerBlockParams& g,
                     ref::Vec& grads) {
  for (const auto& linear : ref::transformer_block_linears()) {
    const ref::Mat& w = g.*linear.weight;
    const ref::Vec& b = g.*linear.bias;
    grads.segment(entry(store, prefix(l) + linear.name + ".weight").offset, w.size()) += flat(w);
    grads.segment(entry(store, prefix(l) + linear.name + ".bias").offset, b.size()) += b;
  }
}

// Reference stack; loss = <stack(x, c), G>.
struct RefStack {
  const Case& t;
  const ParamStore& store;
  uint64_t seed;

  struct Result {
    double loss;
    ref::Mat y, d_x, d_c;
    ref::Vec grads;
  };

  Result run(const ref::Vec& P, const ref::Mat& x, const ref::Mat& c, const ref::Mat& G,
             bool backward) const {
    std::vector<ref::TransformerBlockParams> params;
    std::vector<ref::Mat> inputs;
    std::vector<ref::TransformerBlockForward> fwd;
    ref::Mat h = x;
    for (int l = 0; l < t.layers; ++l) {
      params.push_back(layer_params(store, P, l));
      inputs.push_back(h);
      fwd.push_back(ref::transformer_block_forward(t.config, params[l], h, c, t.lengths,
                                                   layer_seed(seed, l)));
      h = fwd[l].out;
    }
    Result r{flat(h).dot(flat(G)), h, {}, ref::Mat::Zero(t.batch, t.C()), {}};
    if (!backward) return r;
    r.grads = ref::Vec::Zero(P.size());
    ref::Mat dy = G;
    for (int l = t.layers - 1; l >= 0; --l) {
      const auto b = ref::transformer_block_backward(t.config, dy, fwd[l], params[l], inputs[l], c);
      add_layer_grads(store, l, b.grads, r.grads);
      r.d_c += b.d_c;
      dy = b.d_x;
    }
    r.d_x = dy;
    return r;
  }
};

// The library stack: activations per layer, one scratch for all (the backward's temporaries).
struct DeviceStack {
  const Case& t;
  Arena arena;
  std::vector<models::TransformerBlockActs> acts;
  std::vector<models::TransformerBlockParams> params, grads;
  models::TransformerBlockScratch scratch;

  DeviceStack(const Case& t, const ParamStore& store)
      : t(t),
        arena(ctx(),
              t.layers * models::transformer_block_acts_size(t.config, t.batch, t.length) +
                  models::transformer_block_scratch_size(t.config, t.batch, t.length),
              "block stack test") {
    for (int l = 0; l < t.layers; ++l) {
      acts.push_back(models::transformer_block_acts(arena, t.config, t.batch, t.length));
      params.push_back(models::transformer_block_params(store, prefix(l), false));
      grads.push_back(models::transformer_block_params(store, prefix(l), true));
    }
    scratch = models::transformer_block_scratch(arena, t.config, t.batch, t.length);
  }

  const Tensor& forward(const Tensor& x, const Tensor& c, const Tensor& lengths, uint64_t seed) {
    for (const auto& a : acts) fill(ctx(), a.out, std::numeric_limits<float>::quiet_NaN());
    for (int l = 0; l < t.layers; ++l)
      models::transformer_block_forward(ctx(), t.config, acts[l], params[l],
                                        l == 0 ? x : acts[l - 1].out, c, lengths,
                                        layer_seed(seed, l));
    return acts.back().out;
  }

  // The top layer reads d_y; the ones below read and overwrite d_x in place (d_x may alias d_y).
  // d_c[l] is layer l's share of the conditioning gradient.
  void backward(const Tensor& d_x, const std::vector<Guarded>& d_c, const Tensor& d_y,
                const Tensor& x, const Tensor& c, const Tensor& lengths, uint64_t seed) {
    const Tensor* dy = &d_y;
    for (int l = t.layers - 1; l >= 0; --l) {
      models::transformer_block_backward(ctx(), t.config, d_x, d_c[l], grads[l], scratch, *dy,
                                         acts[l], params[l], l == 0 ? x : acts[l - 1].out, c,
                                         lengths, layer_seed(seed, l));
      dy = &d_x;
    }
  }
};

TEST(TransformerBlockModel, ReferenceBackwardMatchesFiniteDifferences) {
  struct Dropouts {
    float attention, residual;
  };
  for (int layers : {1, 2})
    for (const Dropouts dropout : {Dropouts{0.0f, 0.0f}, {0.3f, 0.0f}, {0.0f, 0.4f}, {0.3f, 0.4f}}) {
      const Case t{2, 3, layers, {4, 2, 8, dropout.attention, dropout.residual}, {3, 2}};
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE("seed=" + std::to_string(seed) + " layers=" + std::to_string(layers) +
                   " attention dropout=" + std::to_string(dropout.attention) +
                   " residual dropout=" + std::to_string(dropout.residual));
      const ParamStore store = make_store(t);
      const RefStack stack{t, store, seed};
      const ref::Vec P = random_params(store, seed);
      const ref::Mat x = random_mat(t.rows(), t.C(), seed + 100), c = random_mat(t.batch, t.C(), seed + 101);
      const ref::Mat G = random_mat(t.rows(), t.C(), seed + 102);
      const auto r = stack.run(P, x, c, G, true);
      expect_gradient([&](const ref::Vec& v) { return stack.run(v, x, c, G, false).loss; }, P,
                      r.grads, 1e-6, "parameters");
      expect_gradient(
          [&](const ref::Vec& v) { return stack.run(P, as_mat(v, t.rows(), t.C()), c, G, false).loss; },
          flat(x), flat(r.d_x), 1e-6, "d_x");
      expect_gradient(
          [&](const ref::Vec& v) { return stack.run(P, x, as_mat(v, t.batch, t.C()), G, false).loss; },
          flat(c), flat(r.d_c), 1e-6, "d_c");
    }
}

// NMSE bounds: float32 device against double, through two LayerNorms, attention and the MLP per
// layer.
TEST(TransformerBlockModel, DeviceForwardAndBackwardMatchReference) {
  // Residual dropout over B*L*W = 225, 1105 and 1088 elements: partial and whole 64-element
  // work-items of the dropout kernel.
  const Case cases[] = {{2, 17, 1, {32, 2, 64, 0.0f, 0.0f}, {17, 9}},
                        {3, 5, 1, {15, 3, 24, 0.2f, 0.2f}, {5, 1, 0}},
                        {1, 65, 1, {64, 4, 256, 0.0f, 0.0f}, {63}},
                        {1, 65, 1, {17, 1, 40, 0.0f, 0.3f}, {65}},
                        {2, 17, 2, {32, 2, 64, 0.2f, 0.0f}, {17, 9}},
                        {2, 17, 2, {32, 2, 64, 0.2f, 0.2f}, {17, 9}}};
  for (const Case& t : cases) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " B=" + std::to_string(t.batch) +
                 " L=" + std::to_string(t.length) + " W=" + std::to_string(t.C()) +
                 " layers=" + std::to_string(t.layers) +
                 " attention dropout=" + std::to_string(t.config.attention_dropout) +
                 " residual dropout=" + std::to_string(t.config.residual_dropout));
    ParamStore store = make_store(t);
    store.allocate(ctx());
    const ref::Vec P = random_params(store, seed);
    const ref::Mat x = random_mat(t.rows(), t.C(), seed + 100), c = random_mat(t.batch, t.C(), seed + 101);
    const ref::Mat G = random_mat(t.rows(), t.C(), seed + 102);
    const ref::Vec grads0 = random_vec(int64_t(store.size()), seed + 103);
    upload(ctx(), store.flat_params(), to_floats(P));
    upload(ctx(), store.flat_grads(), to_floats(grads0));

    Guarded gx({t.batch, t.length, t.C()}, "x"), gc({t.batch, t.C()}, "c"),
        gG({t.batch, t.length, t.C()}, "d_y"), d_x({t.batch, t.length, t.C()}, "d_x"),
        len({t.batch}, "lengths", DType::i32);
    std::vector<Guarded> d_c;
    for (int l = 0; l < t.layers; ++l) d_c.emplace_back(Shape{t.batch, t.C()}, "d_c " + std::to_string(l));
    gx.set(x);
    gc.set(c);
    gG.set(G);
    len.set_i32(t.lengths);
    DeviceStack device(t, store);
    // Runs both passes; returns y, d_x, the summed d_c, and the gradients downloaded.
    const auto pass = [&] {
      const std::vector<float> y = download(ctx(), device.forward(gx, gc, len, seed));
      device.backward(d_x, d_c, gG, gx, gc, len, seed);
      ref::Mat d_c_sum = ref::Mat::Zero(t.batch, t.C());
      for (const Guarded& d : d_c) d_c_sum += d.get_mat(t.batch, t.C());
      return std::make_tuple(y, d_x.get(), d_c_sum, download(ctx(), store.flat_grads()));
    };
    const auto [y, got_d_x, got_d_c, g] = pass();

    const auto want = RefStack{t, store, seed}.run(P, x, c, G, true);
    expect_nmse(Eigen::Map<const Eigen::VectorXf>(y.data(), y.size()).cast<double>(), flat(want.y),
                1e-10, "y");
    expect_nmse(got_d_x, flat(want.d_x), 1e-8, "d_x");
    expect_nmse(got_d_c, want.d_c, 1e-8, "d_c");
    for (const auto& e : store.entries()) {
      const int64_t n = shape_numel(e.shape);
      ref::Vec got(n);
      for (int64_t j = 0; j < n; ++j) got[j] = g[e.offset + j] - grads0[e.offset + j];
      const std::string layer = e.name.substr(0, e.name.find('.') + 1);
      if (e.name != layer + "k.bias") {
        expect_nmse(got, want.grads.segment(e.offset, n), 1e-8, "gradient of " + e.name);
        continue;
      }
      // Softmax ignores a shift shared by all keys of a row, so the key bias's gradient is zero
      // (rounding noise on both sides); it must be small against the key weight's.
      const auto& kw = entry(store, layer + "k.weight");
      EXPECT_LE(got.norm(), 1e-4 * want.grads.segment(kw.offset, shape_numel(kw.shape)).norm())
          << "gradient of " << e.name;
    }

    // No atomics anywhere: a second pass from the same state is bit-identical.
    upload(ctx(), store.flat_grads(), to_floats(grads0));
    const auto [y2, d_x2, d_c2, g2] = pass();
    EXPECT_TRUE(y2 == y) << "output differs";
    EXPECT_TRUE(d_x2 == got_d_x) << "d_x differs";
    EXPECT_TRUE(d_c2 == got_d_c) << "d_c differs";
    EXPECT_TRUE(g2 == g) << "parameter gradients differ";
  }
}

// Residual dropout alone (attention dropout off, so a change of seed changes nothing else): the
// out-projection the gate reads is the undropped one times the Philox mask of the block's residual
// stream, bit for bit; equal seeds give equal bits and another seed another output and gradient;
// at p = 0 no mask is drawn: the out-projection is left as computed (the block before residual
// dropout existed) and the seed changes no bit.
TEST(TransformerBlockModel, ResidualDropoutFollowsTheSeedAndIsOffAtZero) {
  for (float p : {0.0f, 0.3f}) {
    const Case t{2, 9, 1, {16, 2, 32, 0.0f, p}, {9, 4}};
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " residual dropout=" + std::to_string(p));
    ParamStore store = make_store(t);
    store.allocate(ctx());
    upload(ctx(), store.flat_params(), to_floats(random_params(store, seed)));
    Guarded gx({t.batch, t.length, t.C()}, "x"), gc({t.batch, t.C()}, "c"),
        gG({t.batch, t.length, t.C()}, "d_y"), d_x({t.batch, t.length, t.C()}, "d_x"),
        len({t.batch}, "lengths", DType::i32);
    std::vector<Guarded> d_c;
    d_c.emplace_back(Shape{t.batch, t.C()}, "d_c");
    gx.set(random_mat(t.rows(), t.C(), seed + 100));
    gc.set(random_mat(t.batch, t.C(), seed + 101));
    gG.set(random_mat(t.rows(), t.C(), seed + 102));
    len.set_i32(t.lengths);
    DeviceStack device(t, store);
    const auto pass = [&](uint64_t pass_seed) {
      const std::vector<float> y = download(ctx(), device.forward(gx, gc, len, pass_seed));
      store.zero_grads(ctx());
      device.backward(d_x, d_c, gG, gx, gc, len, pass_seed);
      return std::make_tuple(y, d_x.get(), download(ctx(), store.flat_grads()));
    };
    const auto [y, got_d_x, g] = pass(seed);

    const models::TransformerBlockActs& a = device.acts[0];
    const std::vector<float> o = download(ctx(), a.o);
    const Tensor projection = make_tensor(ctx(), a.o.shape, "out-projection");
    ops::linear_forward(ctx(), projection, a.att, device.params[0].o_w, device.params[0].o_b);
    const std::vector<float> undropped = download(ctx(), projection);
    const ref::Vec keep = ref::dropout_mask(int64_t(o.size()), p,
                                            models::transformer_block_residual_seed(seed), 0);
    const float scale = static_cast<float>(1.0 / (1.0 - double(p)));
    int dropped = 0;
    for (size_t i = 0; i < o.size(); ++i) {
      const float want = keep[int64_t(i)] != 0 ? undropped[i] * scale : 0.0f;  // scale 1 at p = 0
      ASSERT_EQ(o[i], want) << "o[" << i << "]";
      dropped += keep[int64_t(i)] == 0;
    }
    if (p > 0) EXPECT_GT(dropped, 0) << "no element dropped";

    const auto [y2, d_x2, g2] = pass(seed);
    EXPECT_TRUE(y2 == y && d_x2 == got_d_x && g2 == g) << "equal seeds differ";
    const auto [y3, d_x3, g3] = pass(seed + 1);
    if (p > 0) {
      EXPECT_FALSE(y3 == y) << "another seed gives the same output";
      EXPECT_FALSE(d_x3 == got_d_x) << "another seed gives the same d_x";
      EXPECT_FALSE(g3 == g) << "another seed gives the same parameter gradients";
    } else {
      EXPECT_TRUE(y3 == y && d_x3 == got_d_x && g3 == g) << "the seed matters at p = 0";
    }
  }
}

TEST(TransformerBlockModel, RejectsBadConfigAndShapes) {
  ParamStore store;
  EXPECT_THROW(models::transformer_block_declare(store, prefix(0), {30, 4, 64}), Error);
  EXPECT_THROW(models::transformer_block_declare(store, prefix(0), {8, 2, 16, 0.0f, 1.0f}), Error);
  const TransformerBlockConfig config{8, 2, 16};
  Arena arena(ctx(), models::transformer_block_acts_size(config, 2, 3), "reject test");
  const auto acts = models::transformer_block_acts(arena, config, 2, 3);
  models::transformer_block_declare(store, prefix(0), config);
  store.allocate(ctx());
  const Tensor wrong = make_tensor(ctx(), {2, 4, 8}, "x"), c = make_tensor(ctx(), {2, 8}, "c");
  const Tensor len = make_tensor(ctx(), {2}, "lengths", DType::i32);
  EXPECT_THROW(models::transformer_block_forward(ctx(), config, acts,
                                                 models::transformer_block_params(store, prefix(0), false),
                                                 wrong, c, len, 0),
               Error);
}

}  // namespace
}  // namespace coamd::test
