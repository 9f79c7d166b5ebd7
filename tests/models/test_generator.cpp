// The generator (models/generator, masked_transformer, flow_head) against its double references
// (ref/generator, ref/masked_transformer, ref/flow_head): the training mask, the flow-matching
// loss and every parameter gradient of transformer + head on a padded batch with key padding,
// dropouts, CFG drop and the batch multiplier; the head alone; the inference passes (CFG batch of
// 2B, ODE sampling); the reference gradient by finite differences; preset sizes; the paper preset
// training step; the flow loss falling when a tiny generator trains on fixed latents.
#include <chrono>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <vector>

#include "models/generator.h"
#include "model_test.h"
#include "expect_error.h"
#include "op_test.h"
#include "ops/philox.h"
#include "ref/flow_head.h"
#include "ref/generator.h"
#include "ref/masked_transformer.h"
#include "runtime/error.h"
#include "train/optimizer.h"

namespace coamd::test {
namespace {

using models::GeneratorConfig;
using models::TokenRole;

// Small enough for the double reference, with every feature on: two layers and blocks, padding,
// dropouts, CFG drop at 0.5 so both kinds of sample occur, the multiplier.
GeneratorConfig test_config(int D, int W, int heads, int layers, int text, int head_width,
                            int head_blocks, int frequency_dim, int multiplier) {
  GeneratorConfig c;
  c.transformer = {D, W, layers, heads, 2 * W, text, 0.2f, 0.2f, 0.2f, 1e-6f};
  c.head = {D, W, head_width, head_blocks, frequency_dim, 1e-6f};
  c.multiplier = multiplier;
  c.cfg_drop = 0.5f;
  c.corrupt_noise = 0.3f;  // larger than the paper's, so small batches see every corruption
  c.corrupt_mask = 0.6f;
  return c;
}

ParamStore declared_store(const GeneratorConfig& c) {
  ParamStore store;
  models::masked_transformer_declare(store, "transformer.", c.transformer);
  models::flow_head_declare(store, "head.", c.head);
  return store;
}

models::GeneratorBatch random_batch(const GeneratorConfig& c, const std::vector<int>& lengths,
                                    int length, uint64_t seed) {
  models::GeneratorBatch b;
  b.batch = static_cast<int>(lengths.size());
  b.length = length;
  b.lengths = lengths;
  b.latents = to_floats(random_vec(int64_t(b.batch) * length * c.transformer.channels, seed));
  // Padded rows hold garbage: the generator must ignore them.
  for (int s = 0; s < b.batch; ++s)
    for (int l = lengths[s]; l < length; ++l)
      for (int ch = 0; ch < c.transformer.channels; ++ch)
        b.latents[(size_t(s) * length + l) * c.transformer.channels + ch] = 1e3f;
  b.text = to_floats(random_vec(int64_t(b.batch) * c.transformer.condition, seed + 1));
  return b;
}

TEST(Generator, TrainingMaskStatisticsAndReference) {
  GeneratorConfig c = GeneratorConfig::preset("tiny");
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int L = 49;
  std::vector<int> lengths;
  for (int b = 0; b < 2000; ++b) lengths.push_back(1 + b % L);
  const auto mask = models::training_mask(c, lengths, L, seed);
  const auto twin = ref::training_mask(c, lengths, L, seed);
  EXPECT_TRUE(mask.roles == twin.roles) << "roles differ from the reference";
  EXPECT_TRUE(mask.text_dropped == twin.text_dropped) << "text drops differ from the reference";
  const auto again = models::training_mask(c, lengths, L, seed);
  EXPECT_TRUE(again.roles == mask.roles && again.text_dropped == mask.text_dropped);
  EXPECT_FALSE(models::training_mask(c, lengths, L, seed + 1).roles == mask.roles);

  double ratio_sum = 0, ratio_samples = 0, counts[5] = {}, dropped = 0;
  for (size_t b = 0; b < lengths.size(); ++b) {
    int n = 0;
    for (int l = 0; l < L; ++l) {
      const TokenRole r = mask.roles[b * L + l];
      ASSERT_EQ(r == TokenRole::padding, l >= lengths[b]) << "sample " << b << " token " << l;
      n += models::in_loss(r);
      counts[static_cast<int>(r)] += 1;
    }
    EXPECT_GE(n, 1) << "sample " << b << " has no masked token";
    if (lengths[b] >= 40) ratio_sum += double(n) / lengths[b], ratio_samples += 1;
    dropped += mask.text_dropped[b];
  }
  // E[cos(pi u / 2)] = 2 / pi; the standard errors are ~0.01 (ratio), ~0.005 (shares, drop).
  EXPECT_NEAR(ratio_sum / ratio_samples, 2.0 / M_PI, 0.05);
  const double masked = counts[1] + counts[2] + counts[3];
  EXPECT_NEAR(counts[int(TokenRole::noise)] / masked, 0.1, 0.02);
  EXPECT_NEAR(counts[int(TokenRole::mask_token)] / masked, 0.9 * 0.88, 0.02);
  EXPECT_NEAR(counts[int(TokenRole::kept)] / masked, 0.9 * 0.12, 0.02);
  EXPECT_NEAR(dropped / double(lengths.size()), 0.1, 0.025);
}

TEST(Generator, ReferenceLossGradientMatchesFiniteDifferences) {
  const GeneratorConfig c = test_config(3, 4, 2, 2, 3, 5, 2, 8, 2);
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ParamStore store = declared_store(c);
  const ref::Vec P = random_params(store, seed);
  const auto batch = random_batch(c, {3, 2}, 3, seed + 50);
  ref::ParamMap grads;
  ref::generator_loss(c, unpack_params(store, P), batch, seed, &grads);
  expect_gradient([&](const ref::Vec& v) { return ref::generator_loss(c, unpack_params(store, v), batch, seed); },
                  P, pack_params(store, grads), 1e-6, "parameters");
}

// Downloads the store's gradients minus what it held before.
ref::Vec grads_since(const ParamStore& store, const ref::Vec& before) {
  return to_doubles(download(ctx(), store.flat_grads())) - before;
}

void expect_grads_match(const ParamStore& store, const ref::Vec& got, const ref::Vec& want, double bound) {
  for (const auto& e : store.entries()) {
    const int64_t n = shape_numel(e.shape);
    const ref::Vec g = got.segment(e.offset, n), w = want.segment(e.offset, n);
    if (e.name.size() > 6 && e.name.compare(e.name.size() - 6, 6, "k.bias") == 0 &&
        e.name.rfind("transformer.", 0) == 0) {
      // Softmax ignores a shift shared by all keys, so the key bias's true gradient is zero.
      EXPECT_LE(g.norm(), 1e-4 * (1 + w.norm()) + 1e-6) << "gradient of " << e.name;
      continue;
    }
    expect_nmse(g, w, bound, "gradient of " + e.name);
  }
}

TEST(Generator, DeviceLossAndGradientsMatchReference) {
  struct Case {
    GeneratorConfig config;
    std::vector<int> lengths;
    int length;
  };
  const Case cases[] = {{test_config(8, 16, 2, 2, 6, 24, 2, 256, 4), {5, 3, 1}, 5},
                        {test_config(17, 32, 4, 1, 33, 65, 3, 64, 2), {17, 9}, 17}};
  for (const Case& t : cases) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " D=" + std::to_string(t.config.transformer.channels));
    models::Generator gen(ctx(), t.config, seed);
    const ParamStore& store = gen.params();
    const ref::Vec P = random_params(store, seed);
    const ref::Vec grads0 = random_vec(int64_t(store.size()), seed + 7);
    upload(ctx(), store.flat_params(), to_floats(P));
    upload(ctx(), store.flat_grads(), to_floats(grads0));
    const auto batch = random_batch(t.config, t.lengths, t.length, seed + 50);
    gen.forward(batch, seed);
    const float loss = gen.read_loss();
    gen.backward();
    const ref::Vec got = grads_since(store, grads0);

    ref::ParamMap want_map;
    const double want = ref::generator_loss(t.config, unpack_params(store, P), batch, seed, &want_map);
    EXPECT_NEAR(loss, want, 1e-5 * std::abs(want)) << "loss";
    expect_grads_match(store, got, pack_params(store, want_map), 1e-7);

    // Same seed, same state: bit-identical loss and gradients.
    upload(ctx(), store.flat_grads(), to_floats(grads0));
    gen.forward(batch, seed);
    EXPECT_EQ(gen.read_loss(), loss);
    gen.backward();
    EXPECT_TRUE(grads_since(store, grads0) == got) << "gradients differ between equal runs";
  }
}

TEST(Generator, FlowHeadMatchesReference) {
  for (const auto& [rows, width, blocks] : {std::tuple{17, 33, 2}, std::tuple{64, 16, 1}, std::tuple{1, 65, 3}}) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " rows=" + std::to_string(rows));
    const models::FlowHeadConfig hc{15, 17, width, blocks, 32, 1e-6f};
    ParamStore store;
    models::flow_head_declare(store, "head.", hc);
    store.allocate(ctx());
    const ref::Vec P = random_params(store, seed), grads0 = random_vec(int64_t(store.size()), seed + 1);
    upload(ctx(), store.flat_params(), to_floats(P));
    upload(ctx(), store.flat_grads(), to_floats(grads0));
    const ref::Mat x = random_mat(rows, hc.channels, seed + 2), z = random_mat(rows, hc.condition, seed + 3),
                   d_v = random_mat(rows, hc.channels, seed + 4);
    const ref::Vec t = random_vec(rows, seed + 5, 0, 1);
    Guarded gx({rows, hc.channels}, "x_t"), gt({rows}, "t"), gz({rows, hc.condition}, "z"),
        gdv({rows, hc.channels}, "d_v"), gdz({rows, hc.condition}, "d_z");
    gx.set(x), gt.set(t), gz.set(z), gdv.set(d_v);
    Arena arena(ctx(), models::flow_head_acts_size(hc, rows) + models::flow_head_scratch_size(hc, rows), "head test");
    const auto acts = models::flow_head_acts(arena, hc, rows);
    const auto scratch = models::flow_head_scratch(arena, hc, rows);
    fill(ctx(), acts.v, std::numeric_limits<float>::quiet_NaN());
    const auto p = models::flow_head_params(store, "head.", hc, false), g = models::flow_head_params(store, "head.", hc, true);
    models::flow_head_forward(ctx(), hc, acts, p, gx, gt, gz);
    models::flow_head_backward(ctx(), hc, gdz, g, scratch, gdv, acts, p, gx, gt, gz);
    const ref::ParamMap params = unpack_params(store, P);
    const auto f = ref::flow_head_forward(hc, params, "head.", x, t, z);
    const auto b = ref::flow_head_backward(hc, params, "head.", d_v, f, x, z);
    expect_nmse(to_doubles(download(ctx(), acts.v)), flat(f.v), 1e-10, "v");
    expect_nmse(gdz.get(), flat(b.d_z), 1e-9, "d_z");
    expect_grads_match(store, grads_since(store, grads0), pack_params(store, b.grads), 1e-8);
  }
}

// One t shared by every row (t [1]) and activations kept forward-only, as sampling runs the head:
// the forward against the reference with t repeated, and against the device's own per-row forward
// with every activation kept, at row counts around the GEMM tiles (16, 64) and with three blocks,
// so that the forward-only blocks' two sets of buffers alternate. Every activation starts as NaN,
// so the rows the shared form skips are never read. The backward needs per-row activations kept
// for it, and refuses t [1] and forward-only activations.
TEST(Generator, FlowHeadSharedTimeMatchesReference) {
  const models::FlowHeadConfig hc{15, 17, 33, 3, 32, 1e-6f};
  for (const int rows : {1, 15, 16, 17, 63, 64, 65}) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " rows=" + std::to_string(rows));
    ParamStore store;
    models::flow_head_declare(store, "head.", hc);
    store.allocate(ctx());
    const ref::Vec P = random_params(store, seed);
    upload(ctx(), store.flat_params(), to_floats(P));
    const ref::Mat x = random_mat(rows, hc.channels, seed + 2), z = random_mat(rows, hc.condition, seed + 3);
    const double t = random_vec(1, seed + 5, 0, 1)[0];
    Guarded gx({rows, hc.channels}, "x_t"), gt({1}, "t"), gt_rows({rows}, "t rows"), gz({rows, hc.condition}, "z");
    const ref::Vec t_rows = ref::Vec::Constant(rows, t);
    gx.set(x), gt.set(ref::Vec(t_rows.head(1))), gt_rows.set(t_rows), gz.set(z);
    const auto forward_only = models::FlowHeadKeep::forward_only;
    ASSERT_LT(models::flow_head_acts_size(hc, rows, forward_only), models::flow_head_acts_size(hc, rows));
    const size_t capacity = models::flow_head_acts_size(hc, rows, forward_only) +
                            models::flow_head_acts_size(hc, rows) + models::flow_head_scratch_size(hc, rows);
    Arena arena(ctx(), capacity, "head test");
    fill(ctx(), arena.alloc({int64_t(capacity)}, "poison"), std::numeric_limits<float>::quiet_NaN());
    arena.reset();
    const auto shared = models::flow_head_acts(arena, hc, rows, forward_only);
    const auto per_row = models::flow_head_acts(arena, hc, rows);
    const auto p = models::flow_head_params(store, "head.", hc, false);
    models::flow_head_forward(ctx(), hc, shared, p, gx, gt, gz);
    models::flow_head_forward(ctx(), hc, per_row, p, gx, gt_rows, gz);
    const ref::Vec v = to_doubles(download(ctx(), shared.v));
    const auto f = ref::flow_head_forward(hc, unpack_params(store, P), "head.", x, t_rows, z);
    expect_nmse(v, flat(f.v), 1e-10, "v with a shared t");
    expect_nmse(v, to_doubles(download(ctx(), per_row.v)), 1e-12, "shared t against t per row");
    const auto scratch = models::flow_head_scratch(arena, hc, rows);
    const auto g = models::flow_head_params(store, "head.", hc, true);
    expect_error([&] { models::flow_head_backward(ctx(), hc, Tensor(), g, scratch, shared.v, shared, p, gx, gt_rows, gz); },
                 Status::invalid_argument, {"flow_head_backward", "kept forward-only"});
    if (rows == 1) continue;  // t [1] is t per row
    expect_error([&] { models::flow_head_backward(ctx(), hc, Tensor(), g, scratch, per_row.v, per_row, p, gx, gt, gz); },
                 Status::invalid_argument, {"flow_head_backward", "'t'", "forward-only"});
  }
}

// The inference pass against the reference without dropout: conditional rows and, with guidance,
// the second half with zero text.
TEST(Generator, ConditionTokensMatchReference) {
  const GeneratorConfig c = test_config(8, 16, 2, 2, 6, 24, 2, 32, 4);
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  models::Generator gen(ctx(), c, seed);
  const ref::Vec P = random_params(gen.params(), seed);
  upload(ctx(), gen.params().flat_params(), to_floats(P));
  const int B = 3, L = 6, D = c.transformer.channels;
  const std::vector<int> lengths = {6, 4, 1};
  const ref::Mat tokens = random_mat(B * L, D, seed + 1);
  const ref::Mat text = random_mat(B, c.transformer.condition, seed + 2);
  std::vector<uint8_t> masked(B * L);
  for (int r = 0; r < B * L; ++r) masked[r] = (r * 7 + int(seed % 5)) % 3 == 0;
  Guarded gtok({B, L, D}, "tokens");
  gtok.set(tokens);
  const auto params = unpack_params(gen.params(), P);
  for (bool guidance : {false, true}) {
    const Tensor z = gen.condition_tokens(gtok, masked, lengths, to_floats(flat(text)), guidance);
    const int S = guidance ? 2 * B : B;
    ASSERT_EQ(z.dim(0), S);
    ref::Mat tok2(S * L, D), text2 = ref::Mat::Zero(S, c.transformer.condition);
    ref::Vec keep(S * L), mask_in(S * L);
    std::vector<int> len2;
    for (int s = 0; s < S; ++s) {
      len2.push_back(lengths[s % B]);
      if (s < B) text2.row(s) = text.row(s);
      for (int l = 0; l < L; ++l) {
        const int r = (s % B) * L + l;
        tok2.row(s * L + l) = tokens.row(r);
        keep[s * L + l] = l < lengths[s % B] && !masked[r];
        mask_in[s * L + l] = l < lengths[s % B] && masked[r];
      }
    }
    const auto want = ref::masked_transformer_forward(c.transformer, params, "transformer.", tok2, keep,
                                                      mask_in, text2, len2, false, 0);
    expect_nmse(to_doubles(download(ctx(), z)), flat(want.out), 1e-10, guidance ? "z with guidance" : "z");
  }
}

// The ODE sampler: against the reference steps on a random head (Euler and Heun, with CFG), on a
// head whose velocity is a known constant (only the output bias is non-zero: x(1) = x(0) + b), and
// with s = 1 equal to the conditional velocity.
TEST(Generator, FlowSamplingMatchesReferenceAndAnalytic) {
  const GeneratorConfig c = test_config(8, 16, 2, 1, 6, 24, 2, 32, 4);
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  models::Generator gen(ctx(), c, seed);
  const ParamStore& store = gen.params();
  const ref::Vec P = random_params(store, seed);
  upload(ctx(), store.flat_params(), to_floats(P));
  const int M = 7, D = c.head.channels, W = c.head.condition;
  const ref::Mat zc = random_mat(M, W, seed + 1), zu = random_mat(M, W, seed + 2), x0 = random_mat(M, D, seed + 3);
  Guarded gzc({M, W}, "z_cond"), gzu({M, W}, "z_uncond"), gx0({M, D}, "noise");
  gzc.set(zc), gzu.set(zu), gx0.set(x0);
  const auto params = unpack_params(store, P);
  const auto head_v = [&](const ref::Mat& z) {
    return [&, z](const ref::Mat& x, double t) {
      return ref::flow_head_forward(c.head, params, "head.", x, ref::Vec::Constant(M, t), z).v;
    };
  };
  for (auto solver : {models::OdeSolver::euler, models::OdeSolver::heun}) {
    const float s = 2.5f;
    const int steps = 3;
    const ref::VelocityField guided = [&](const ref::Mat& x, double t) {
      return ref::guided_velocity(head_v(zc)(x, t), head_v(zu)(x, t), s);
    };
    ref::Mat want = x0;
    for (int i = 0; i < steps; ++i) want = ref::ode_step(guided, want, double(float(i) / steps), 1.0 / steps, solver);
    const Tensor got = gen.sample_flow(gzc, gzu, gx0, {steps, solver, s});
    expect_nmse(to_doubles(download(ctx(), got)), flat(want), 1e-9, solver == models::OdeSolver::euler ? "euler" : "heun");
  }
  // s = 1 gives the conditional velocity.
  const ref::Vec v_cond = to_doubles(download(ctx(), gen.velocity(gx0, 0.3f, gzc, Tensor(), 1.0f)));
  const ref::Vec v_one = to_doubles(download(ctx(), gen.velocity(gx0, 0.3f, gzc, gzu, 1.0f)));
  expect_nmse(v_one, v_cond, 1e-12, "CFG with s = 1");
  expect_nmse(v_cond, flat(head_v(zc)(x0, 0.3f)), 1e-10, "conditional velocity");

  // Constant velocity b: both solvers land on x0 + b.
  std::vector<float> zero(store.size(), 0.0f);
  upload(ctx(), store.flat_params(), zero);
  const ref::Vec b = random_vec(D, seed + 9);
  upload(ctx(), store.param("head.out.bias"), to_floats(b));
  const ref::Mat want = x0 + ref::Mat::Ones(M, 1) * b.transpose();
  for (auto solver : {models::OdeSolver::euler, models::OdeSolver::heun})
    expect_nmse(to_doubles(download(ctx(), gen.sample_flow(gzc, gzu, gx0, {10, solver, 4.5f}))), flat(want),
                1e-12, "constant velocity");
}

TEST(Generator, PresetParameterCounts) {
  for (const char* name : {"tiny", "small", "paper"}) {
    const GeneratorConfig c = GeneratorConfig::preset(name);
    ParamStore t, h;
    models::masked_transformer_declare(t, "", c.transformer);
    models::flow_head_declare(h, "", c.head);
    EXPECT_GT(t.parameter_count(), 0) << name;
    if (std::string(name) == "paper") {
      // model-spec §3 and §4: 114.39 M (6 layers) and 270.88 M.
      EXPECT_NEAR(t.parameter_count() / 1e6, 114.39, 0.005);
      EXPECT_NEAR(h.parameter_count() / 1e6, 270.88, 0.005);
    }
    const GeneratorConfig back = GeneratorConfig::from_json(c.to_json());
    EXPECT_EQ(back.to_json(), c.to_json()) << name;
  }
  EXPECT_THROW(GeneratorConfig::preset("huge"), Error);
  EXPECT_THROW(GeneratorConfig::from_json("{"), Error);
  GeneratorConfig bad = GeneratorConfig::preset("tiny");
  bad.head.condition = 7;
  EXPECT_THROW(models::Generator(ctx(), bad, 0), Error);
  bad = GeneratorConfig::preset("tiny");
  bad.transformer.residual_dropout = 1.0f;
  EXPECT_THROW(models::Generator(ctx(), bad, 0), Error);
}

// Every preset has the spec's dropouts (0.2 after the positional encoding, on the attention
// probabilities and on the attention branch); a config written before residual dropout existed
// (the committed default model's) reads with it off, as that model was trained, the rest as written.
TEST(Generator, ConfigDropoutsAndConfigsWithoutResidualDropout) {
  for (const char* name : {"tiny", "small", "paper"}) {
    const models::MaskedTransformerConfig t = GeneratorConfig::preset(name).transformer;
    EXPECT_EQ(t.dropout, 0.2f) << name;
    EXPECT_EQ(t.attention_dropout, 0.2f) << name;
    EXPECT_EQ(t.residual_dropout, 0.2f) << name;
  }
  GeneratorConfig c = GeneratorConfig::preset("small");
  c.transformer.residual_dropout = 0.35f;
  EXPECT_EQ(GeneratorConfig::from_json(c.to_json()).transformer.residual_dropout, 0.35f);
  auto json = nlohmann::json::parse(c.to_json());
  ASSERT_EQ(json["transformer"].erase("residual_dropout"), 1u);
  const GeneratorConfig old = GeneratorConfig::from_json(json.dump());
  EXPECT_EQ(old.transformer.residual_dropout, 0.0f);
  c.transformer.residual_dropout = 0.0f;
  EXPECT_EQ(old.to_json(), c.to_json());
}

// The spec's init, deterministic in the seed: equal seeds give equal bits, and the zero-initialised
// parts (adaLN, output layer, mask token) are zero.
TEST(Generator, InitIsDeterministic) {
  const GeneratorConfig c = test_config(8, 16, 2, 2, 6, 24, 2, 32, 2);
  const uint64_t seed = fresh_seed();
  models::Generator a(ctx(), c, seed), b(ctx(), c, seed), other(ctx(), c, seed + 1);
  const auto pa = download(ctx(), a.params().flat_params());
  EXPECT_TRUE(pa == download(ctx(), b.params().flat_params()));
  EXPECT_FALSE(pa == download(ctx(), other.params().flat_params()));
  for (const char* zero : {"transformer.mask_token", "transformer.block1.adaln.weight",
                           "head.block0.adaln.weight", "head.final.adaln.weight", "head.out.weight"})
    for (float v : download(ctx(), a.params().param(zero))) ASSERT_EQ(v, 0.0f) << zero;
  double sq = 0;
  const auto w = download(ctx(), a.params().param("transformer.block0.fc1.weight"));
  for (float v : w) sq += double(v) * v;
  EXPECT_NEAR(std::sqrt(sq / w.size()), 0.02, 0.004);  // N(0, 0.02)
}

TEST(Generator, RejectsBadBatches) {
  const GeneratorConfig c = test_config(8, 16, 2, 1, 6, 24, 1, 32, 2);
  models::Generator gen(ctx(), c, 1);
  auto batch = random_batch(c, {3, 2}, 3, 1);
  batch.latents.pop_back();
  EXPECT_THROW(gen.forward(batch, 0), Error);
  batch = random_batch(c, {3, 4}, 3, 1);
  EXPECT_THROW(gen.forward(batch, 0), Error);
  EXPECT_THROW(gen.backward(), Error);
  batch = random_batch(c, {3, 2}, 3, 1);
  batch.text.resize(5);
  EXPECT_THROW(gen.forward(batch, 0), Error);
}

// One full training step of the paper preset (385 M parameters) on a batch of 2 short clips.
TEST(Generator, PaperPresetTrainingStep) {
  const auto start = std::chrono::steady_clock::now();
  const GeneratorConfig c = GeneratorConfig::preset("paper");
  models::Generator gen(ctx(), c, 3);
  EXPECT_NEAR(gen.transformer_parameters() / 1e6, 114.39, 0.005);
  EXPECT_NEAR(gen.head_parameters() / 1e6, 270.88, 0.005);
  train::AdamW opt(ctx(), gen.params(), {0.9f, 0.99f, 1e-8f, 1e-5f, 1.0f});
  const auto batch = random_batch(c, {4, 2}, 4, 5);
  const Tensor out_w = gen.params().param("head.out.weight");
  gen.forward(batch, 11);
  gen.backward();
  opt.step(ctx(), 2e-4f);
  const float loss = gen.read_loss();
  EXPECT_TRUE(std::isfinite(loss)) << loss;
  EXPECT_GT(loss, 0.0f);
  // The zero-initialised output layer moved.
  const auto w = download(ctx(), out_w);
  double moved = 0;
  for (float v : w) moved += std::abs(v);
  EXPECT_GT(moved, 0.0);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("paper preset: construct + one step %.1f s\n", seconds);
}

// A tiny generator on four fixed clips whose latents are smooth functions of a per-clip text
// vector: the flow loss must fall well below its start within a few hundred AdamW steps.
TEST(Generator, TinyFlowLossFalls) {
  GeneratorConfig c = GeneratorConfig::preset("tiny");
  c.transformer.channels = c.head.channels = 16;
  c.transformer.condition = 8;
  const int B = 4, L = 12, D = c.transformer.channels;
  models::Generator gen(ctx(), c, 7);
  train::AdamW opt(ctx(), gen.params(), {0.9f, 0.99f, 1e-8f, 0.0f, 1.0f});
  models::GeneratorBatch batch;
  batch.batch = B, batch.length = L, batch.lengths = {12, 10, 12, 8};
  for (int b = 0; b < B; ++b) {
    for (int l = 0; l < L; ++l)
      for (int ch = 0; ch < D; ++ch)
        batch.latents.push_back(std::sin(0.4f * l * (1 + ch % 3) + b + 0.7f * ch));
    for (int k = 0; k < c.transformer.condition; ++k) batch.text.push_back(std::cos(1.3f * b + k));
  }
  const int steps = 300;
  double first = 0, last = 0;
  for (int step = 0; step < steps; ++step) {
    gen.params().zero_grads(ctx());
    gen.forward(batch, 1000 + step);
    gen.backward();
    opt.step(ctx(), 1e-3f);
    const float loss = gen.read_loss();
    ASSERT_TRUE(std::isfinite(loss)) << "step " << step;
    if (step < 20) first += loss / 20;
    if (step >= steps - 50) last += loss / 50;
  }
  std::printf("tiny flow loss: first 20 steps %.3f, last 50 %.3f\n", first, last);
  EXPECT_LT(last, 0.6 * first);
}

}  // namespace
}  // namespace coamd::test
