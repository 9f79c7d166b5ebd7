// models::encoder_layer (post-norm, fused in_proj, four dropouts) against ref::encoder_layer: a
// stack of one or two layers with padded keys, output, d_x and every parameter gradient
// (accumulated onto what the store held), with and without dropout, a second pass bit-identical, and the input gradient
// alone (no parameter gradient touched). The reference backward is checked by finite differences.
#include <limits>
#include <tuple>

#include "model_test.h"
#include "models/encoder_layer.h"

namespace coamd::test {
namespace {

using models::EncoderLayerConfig;

struct Case {
  int batch, length, layers;
  EncoderLayerConfig config;
  std::vector<int> lengths;
  int64_t rows() const { return int64_t{batch} * length; }
  int W() const { return config.width; }
};

std::string prefix(int l) { return "layer" + std::to_string(l) + "."; }
int first_site(int l) { return l * models::kEncoderLayerDropoutSites; }

ParamStore make_store(const Case& t) {
  ParamStore store;
  for (int l = 0; l < t.layers; ++l) models::encoder_layer_declare(store, prefix(l), t.config);
  return store;
}

// loss = <stack(x), G>.
struct RefStack {
  const Case& t;
  uint64_t seed;
  bool train;
  struct Result {
    double loss;
    ref::Mat y, d_x;
    ref::NamedParams grads;
  };
  Result run(const ref::NamedParams& P, const ref::Mat& x, const ref::Mat& G, bool backward) const {
    std::vector<ref::Mat> inputs;
    std::vector<ref::EncoderLayerForward> fwd;
    ref::Mat h = x;
    for (int l = 0; l < t.layers; ++l) {
      inputs.push_back(h);
      fwd.push_back(ref::encoder_layer_forward(t.config, P, prefix(l), h, t.lengths, train, seed,
                                               first_site(l)));
      h = fwd.back().out;
    }
    Result r{flat(h).dot(flat(G)), h, {}, {}};
    if (!backward) return r;
    ref::Mat d = G;
    for (int l = t.layers - 1; l >= 0; --l)
      d = ref::encoder_layer_backward(t.config, P, prefix(l), d, fwd[l], inputs[l], t.lengths,
                                      train, seed, first_site(l), r.grads);
    r.d_x = d;
    return r;
  }
};

TEST(EncoderLayer, ReferenceBackwardMatchesFiniteDifferences) {
  for (int layers : {1, 2})
    for (float dropout : {0.0f, 0.3f}) {
      const Case t{2, 3, layers, {4, 2, 6, dropout}, {3, 2}};
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE("seed=" + std::to_string(seed) + " layers=" + std::to_string(layers) +
                   " dropout=" + std::to_string(dropout));
      const ParamStore store = make_store(t);
      const RefStack stack{t, seed, true};
      const ref::NamedParams P = random_named_params(store, seed);
      const ref::Mat x = random_mat(t.rows(), t.W(), seed + 100), G = random_mat(t.rows(), t.W(), seed + 101);
      const auto r = stack.run(P, x, G, true);
      expect_gradient(
          [&](const ref::Vec& v) { return stack.run(unpack_params(store, v), x, G, false).loss; },
          pack_params(store, P), pack_params(store, r.grads), 1e-6, "parameters");
      expect_gradient(
          [&](const ref::Vec& v) { return stack.run(P, as_mat(v, t.rows(), t.W()), G, false).loss; },
          flat(x), flat(r.d_x), 1e-6, "d_x");
    }
}

TEST(EncoderLayer, DeviceForwardAndBackwardMatchReference) {
  const Case cases[] = {{2, 17, 1, {32, 2, 64, 0.0f}, {17, 9}},
                        {3, 5, 1, {15, 3, 24, 0.2f}, {5, 1, 3}},
                        {1, 65, 1, {64, 4, 128, 0.0f}, {63}},
                        {2, 17, 2, {32, 4, 48, 0.2f}, {17, 9}}};
  for (const Case& t : cases) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " B=" + std::to_string(t.batch) +
                 " L=" + std::to_string(t.length) + " W=" + std::to_string(t.W()) +
                 " layers=" + std::to_string(t.layers));
    ParamStore store = make_store(t);
    store.allocate(ctx());
    const ref::NamedParams P = random_named_params(store, seed);
    const ref::Mat x = random_mat(t.rows(), t.W(), seed + 100), G = random_mat(t.rows(), t.W(), seed + 101);
    const ref::Vec grads0 = random_vec(int64_t(store.size()), seed + 102);
    upload(ctx(), store.flat_params(), to_floats(pack_params(store, P)));

    Guarded gx({t.batch, t.length, t.W()}, "x"), gG({t.batch, t.length, t.W()}, "d_y"),
        d_x({t.batch, t.length, t.W()}, "d_x"), len({t.batch}, "lengths", DType::i32);
    gx.set(x);
    gG.set(G);
    len.set_i32(std::vector<int32_t>(t.lengths.begin(), t.lengths.end()));
    Arena arena(ctx(),
                t.layers * models::encoder_layer_acts_size(t.config, t.batch, t.length) +
                    models::encoder_layer_scratch_size(t.config, t.batch, t.length),
                "encoder layer test");
    std::vector<models::EncoderLayerActs> acts;
    for (int l = 0; l < t.layers; ++l)
      acts.push_back(models::encoder_layer_acts(arena, t.config, t.batch, t.length));
    const auto scratch = models::encoder_layer_scratch(arena, t.config, t.batch, t.length);
    // Both passes; the top layer reads d_y, the ones below read and overwrite d_x in place.
    const auto pass = [&](bool param_grads) {
      for (const auto& a : acts) fill(ctx(), a.out, std::numeric_limits<float>::quiet_NaN());
      for (int l = 0; l < t.layers; ++l)
        models::encoder_layer_forward(ctx(), t.config, acts[l],
                                      models::encoder_layer_params(store, prefix(l), false),
                                      l == 0 ? gx.tensor() : acts[l - 1].out, len, true, seed,
                                      first_site(l));
      const std::vector<float> y = download(ctx(), acts.back().out);
      const Tensor* dy = &gG.tensor();
      for (int l = t.layers - 1; l >= 0; --l) {
        const auto grads = param_grads ? models::encoder_layer_params(store, prefix(l), true)
                                       : models::EncoderLayerParams{};
        models::encoder_layer_backward(ctx(), t.config, d_x, grads, scratch, *dy, acts[l],
                                       models::encoder_layer_params(store, prefix(l), false),
                                       l == 0 ? gx.tensor() : acts[l - 1].out, len, true, seed,
                                       first_site(l));
        dy = &d_x.tensor();
      }
      return std::make_tuple(y, d_x.get(), to_doubles(download(ctx(), store.flat_grads())));
    };
    upload(ctx(), store.flat_grads(), to_floats(grads0));
    const auto [y, got_d_x, g] = pass(true);
    const auto want = RefStack{t, seed, true}.run(P, x, G, true);
    expect_nmse(to_doubles(y), flat(want.y), 1e-10, "y");
    expect_nmse(got_d_x, flat(want.d_x), 1e-8, "d_x");
    expect_grads_match(store, g - grads0, want.grads, 1e-8);
    // A second pass from the same state is bit-identical.
    upload(ctx(), store.flat_grads(), to_floats(grads0));
    const auto [y2, d_x2, g2] = pass(true);
    EXPECT_TRUE(y2 == y) << "output differs";
    EXPECT_TRUE(d_x2 == got_d_x) << "d_x differs";
    EXPECT_TRUE(g2 == g) << "parameter gradients differ";
    // The input gradient alone leaves the parameter gradients as they were.
    upload(ctx(), store.flat_grads(), to_floats(grads0));
    const auto [y3, d_x3, g3] = pass(false);
    EXPECT_TRUE(d_x3 == got_d_x) << "d_x without parameter gradients differs";
    EXPECT_TRUE(g3 == to_doubles(to_floats(grads0))) << "parameter gradients were touched";
  }
}

TEST(EncoderLayer, RejectsBadConfigAndShapes) {
  ParamStore store;
  EXPECT_THROW(models::encoder_layer_declare(store, prefix(0), {30, 4, 64}), Error);
  EXPECT_THROW(models::encoder_layer_declare(store, prefix(0), {8, 2, 16, 1.0f}), Error);
  const EncoderLayerConfig config{8, 2, 16};
  Arena arena(ctx(), models::encoder_layer_acts_size(config, 2, 3), "reject test");
  const auto acts = models::encoder_layer_acts(arena, config, 2, 3);
  models::encoder_layer_declare(store, prefix(0), config);
  store.allocate(ctx());
  const Tensor wrong = make_tensor(ctx(), {2, 4, 8}, "x");
  const Tensor len = make_tensor(ctx(), {2}, "lengths", DType::i32);
  EXPECT_THROW(models::encoder_layer_forward(ctx(), config, acts,
                                             models::encoder_layer_params(store, prefix(0), false),
                                             wrong, len, false, 0, 0),
               Error);
}

}  // namespace
}  // namespace coamd::test
