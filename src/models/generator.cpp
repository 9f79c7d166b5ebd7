#include "models/generator.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numeric>

#include "io/json_fields.h"
#include "models/slots.h"
#include "ops/dropout.h"
#include "ops/elementwise.h"
#include "ops/embedding.h"
#include "ops/linear.h"
#include "ops/loss.h"
#include "ops/philox.h"
#include "runtime/error.h"

namespace coamd::models {
namespace {

namespace philox = ops::philox;

const char* kTransformerPrefix = "transformer.";
const char* kHeadPrefix = "head.";

// Rows of a per-row scalar [N] as the single input column of a broadcasting Linear (see
// masked_transformer.cpp): Linear(in [N, 1], weight [D, 1]) is the outer product.
Tensor column(const Tensor& t) { return t.reshaped({t.numel(), 1}); }

float uniform_at(uint64_t seed, uint64_t element) {
  return philox::uniform(philox::stream_bits(seed, element));
}

// An arena whose buffer only grows: views are re-carved whenever the shapes change.
Arena& arena_for(Context& ctx, std::unique_ptr<Arena>& arena, size_t elements, const char* name) {
  if (!arena || arena->capacity() < elements) {
    arena.reset();
    arena = std::make_unique<Arena>(ctx, elements, name);
  }
  arena->reset();
  return *arena;
}

}  // namespace

GeneratorConfig GeneratorConfig::preset(const std::string& name) {
  GeneratorConfig c;
  auto set = [&](int latent, int width, int layers, int heads, int head_width, int head_blocks,
                 int text) {
    c.transformer.channels = c.head.channels = latent;
    c.transformer.width = c.head.condition = width;
    c.transformer.layers = layers;
    c.transformer.heads = heads;
    c.transformer.ffn = 4 * width;
    c.transformer.condition = text;
    c.head.width = head_width;
    c.head.blocks = head_blocks;
  };
  if (name == "tiny")
    set(64, 128, 2, 4, 128, 3, 64);
  else if (name == "small")
    set(256, 384, 4, 6, 512, 6, 256);
  else if (name == "paper")
    set(512, 1024, 6, 16, 1792, 16, 512);
  else
    fail(Status::invalid_argument, "generator: unknown preset '" + name + "' (tiny, small, paper)");
  return c;
}

std::string GeneratorConfig::to_json() const {
  const MaskedTransformerConfig& t = transformer;
  return nlohmann::json{
      {"transformer", {{"channels", t.channels}, {"width", t.width}, {"layers", t.layers},
                       {"heads", t.heads}, {"ffn", t.ffn}, {"condition", t.condition},
                       {"dropout", t.dropout}, {"attention_dropout", t.attention_dropout},
                       {"residual_dropout", t.residual_dropout}, {"eps", t.eps}}},
      {"head", {{"channels", head.channels}, {"condition", head.condition}, {"width", head.width},
                {"blocks", head.blocks}, {"frequency_dim", head.frequency_dim}, {"eps", head.eps}}},
      {"multiplier", multiplier}, {"cfg_drop", cfg_drop}, {"corrupt_noise", corrupt_noise},
      {"corrupt_mask", corrupt_mask}}
      .dump();
}

GeneratorConfig GeneratorConfig::from_json(const std::string& text) {
  GeneratorConfig c;
  try {
    const std::string what = "generator config";
    const auto j = nlohmann::json::parse(text);
    const auto t = j.value("transformer", nlohmann::json::object());
    MaskedTransformerConfig& m = c.transformer;
    m.channels = io::json_field(t, "channels", m.channels, what);
    m.width = io::json_field(t, "width", m.width, what);
    m.layers = io::json_field(t, "layers", m.layers, what);
    m.heads = io::json_field(t, "heads", m.heads, what);
    m.ffn = io::json_field(t, "ffn", m.ffn, what);
    m.condition = io::json_field(t, "condition", m.condition, what);
    m.dropout = io::json_field(t, "dropout", m.dropout, what);
    m.attention_dropout = io::json_field(t, "attention_dropout", m.attention_dropout, what);
    // A config without the key predates residual dropout: its model was trained without it.
    m.residual_dropout = io::json_field(t, "residual_dropout", 0.0f, what);
    m.eps = io::json_field(t, "eps", m.eps, what);
    const auto h = j.value("head", nlohmann::json::object());
    FlowHeadConfig& f = c.head;
    f.channels = io::json_field(h, "channels", f.channels, what);
    f.condition = io::json_field(h, "condition", f.condition, what);
    f.width = io::json_field(h, "width", f.width, what);
    f.blocks = io::json_field(h, "blocks", f.blocks, what);
    f.frequency_dim = io::json_field(h, "frequency_dim", f.frequency_dim, what);
    f.eps = io::json_field(h, "eps", f.eps, what);
    c.multiplier = io::json_field(j, "multiplier", c.multiplier, what);
    c.cfg_drop = io::json_field(j, "cfg_drop", c.cfg_drop, what);
    c.corrupt_noise = io::json_field(j, "corrupt_noise", c.corrupt_noise, what);
    c.corrupt_mask = io::json_field(j, "corrupt_mask", c.corrupt_mask, what);
  } catch (const nlohmann::json::exception& e) {
    fail(Status::format_error, std::string("generator config JSON: ") + e.what());
  }
  return c;
}

void GeneratorConfig::check() const {
  require(head.channels == transformer.channels,
          "generator: head.channels " + std::to_string(head.channels) +
              " differs from transformer.channels " + std::to_string(transformer.channels));
  require(head.condition == transformer.width,
          "generator: head.condition " + std::to_string(head.condition) +
              " differs from transformer.width " + std::to_string(transformer.width));
  require(multiplier >= 1, "generator: multiplier must be >= 1, got " + std::to_string(multiplier));
  for (float p : {cfg_drop, corrupt_noise, corrupt_mask})
    require(p >= 0 && p <= 1, "generator: cfg_drop, corrupt_noise and corrupt_mask must be in [0, 1]");
}

TrainingMask training_mask(const GeneratorConfig& config, const std::vector<int>& lengths,
                           int length, uint64_t seed) {
  constexpr double kHalfPi = 1.57079632679489661923;
  const int B = static_cast<int>(lengths.size());
  const uint64_t ratio_seed = philox::derive_seed(seed, kStreamMaskRatio),
                 order_seed = philox::derive_seed(seed, kStreamOrder),
                 corrupt_seed = philox::derive_seed(seed, kStreamCorrupt),
                 drop_seed = philox::derive_seed(seed, kStreamTextDrop);
  // The upper bound of the mask-token draws, noise <= c < mask_share (in double, then rounded).
  const double noise_share = config.corrupt_noise;
  const float mask_share = static_cast<float>(noise_share + (1.0 - noise_share) * config.corrupt_mask);
  TrainingMask mask;
  mask.roles.assign(static_cast<size_t>(B) * length, TokenRole::padding);
  mask.text_dropped.resize(B);
  std::vector<int> order(length);
  std::vector<float> score(length);
  for (int b = 0; b < B; ++b) {
    const int m = lengths[b];
    require(m >= 1 && m <= length, "training_mask: length " + std::to_string(m) + " of sample " +
                                       std::to_string(b) + " is outside [1, " +
                                       std::to_string(length) + "]");
    const double r = std::cos(kHalfPi * uniform_at(ratio_seed, b));
    const int n = std::clamp(static_cast<int>(std::lround(m * r)), 1, m);
    const uint64_t row = static_cast<uint64_t>(b) * length;
    for (int l = 0; l < m; ++l) score[l] = uniform_at(order_seed, row + l);
    order.resize(m);
    std::iota(order.begin(), order.end(), 0);
    // Ties (equal 24-bit draws) fall back to the position, so the order is a pure function of seed.
    std::sort(order.begin(), order.end(),
              [&](int i, int j) { return score[i] < score[j] || (score[i] == score[j] && i < j); });
    for (int l = 0; l < m; ++l) mask.roles[row + l] = TokenRole::visible;
    for (int k = 0; k < n; ++k) {
      const int l = order[k];
      const float c = uniform_at(corrupt_seed, row + l);
      mask.roles[row + l] = c < config.corrupt_noise ? TokenRole::noise
                            : c < mask_share        ? TokenRole::mask_token
                                                    : TokenRole::kept;
    }
    mask.text_dropped[b] = uniform_at(drop_seed, b) < config.cfg_drop ? 1 : 0;
  }
  return mask;
}

struct Generator::Impl {
  MaskedTransformerParams tp, tg;
  FlowHeadParams hp, hg;

  // Training: the batch's device copies, and the flow-matching tensors of the R = K n rows the
  // head runs on (the n loss tokens, K times), carved anew each step from an arena sized for
  // every token.
  struct TrainBuffers {
    Tensor tokens, keep, masked, text, d_z, loss;
  };
  struct FlowBuffers {
    Tensor x1, x1_rep, z_rep, d_z_rep, t, x0, u, t_wide, x_t, d_v, loss_mask;
  };
  int batch = 0, length = 0;
  std::unique_ptr<Arena> train_arena, flow_arena;
  TrainBuffers tb;
  FlowBuffers fb;
  Tensor train_lengths, rows;  // rows: int32 [R], the token each head row belongs to
  std::vector<int32_t> host_rows;
  MaskedTransformerActs t_acts;
  MaskedTransformerScratch t_scratch;
  FlowHeadActs h_acts;
  FlowHeadScratch h_scratch;
  StagedUpload<float> up_tokens, up_keep, up_masked, up_text, up_x1, up_loss_mask;
  StagedUpload<int32_t> up_lengths, up_rows;
  TrainingMask mask;
  uint64_t transformer_seed = 0;
  float loss_scale = 1.0f;  // a shard's weight in its global batch's loss (GeneratorShard)
  bool has_forward = false;

  // Inference transformer over S = B or 2B samples.
  struct InferBuffers {
    Tensor tokens, keep, masked, text;
  };
  int infer_samples = 0, infer_length = 0;
  std::unique_ptr<Arena> infer_arena;
  InferBuffers ib;
  Tensor infer_lengths;
  MaskedTransformerActs i_acts;

  // Flow sampling over M tokens (R = M or 2M head rows).
  struct SampleBuffers {
    Tensor x_rows, z_rows, t, x, v1, x_pred, v_mix;
  };
  int64_t sample_tokens = 0;
  bool sample_guided = false;
  std::unique_ptr<Arena> sample_arena;
  SampleBuffers sb;
  FlowHeadActs f_acts;
};

namespace {

using TB = Generator::Impl::TrainBuffers;
std::vector<Slot<TB>> train_slots(const GeneratorConfig& c, int B, int L) {
  return {{&TB::tokens, "tokens", {B, L, c.transformer.channels}},
          {&TB::keep, "keep", {int64_t{B} * L}},
          {&TB::masked, "masked", {int64_t{B} * L}},
          {&TB::text, "text", {B, c.transformer.condition}},
          {&TB::d_z, "d_z", {B, L, c.transformer.width}},
          {&TB::loss, "loss", {1}}};
}

// The head's row count is rounded up to a multiple of this: the padding rows (masked out of the
// loss) keep the number of distinct GEMM and kernel shapes, hence of kernel builds, small.
constexpr int64_t kRowBucket = 64;
int64_t head_rows(const GeneratorConfig& c, int64_t n) {
  return (n * c.multiplier + kRowBucket - 1) / kRowBucket * kRowBucket;
}

// For n loss tokens: K n head rows, padded to head_rows.
using FB = Generator::Impl::FlowBuffers;
std::vector<Slot<FB>> flow_slots(const GeneratorConfig& c, int64_t n) {
  const int64_t R = head_rows(c, n), D = c.transformer.channels, W = c.transformer.width;
  return {{&FB::x1, "x1", {n, D}},            {&FB::x1_rep, "x1 tiled", {R, D}},
          {&FB::z_rep, "z tiled", {R, W}},    {&FB::d_z_rep, "d_z tiled", {R, W}},
          {&FB::t, "t", {R}},                 {&FB::x0, "x0", {R, D}},
          {&FB::u, "u", {R, D}},              {&FB::t_wide, "t wide", {R, D}},
          {&FB::x_t, "x_t", {R, D}},          {&FB::d_v, "d_v", {R, D}},
          {&FB::loss_mask, "loss mask", {R}}};
}

size_t flow_arena_size(const GeneratorConfig& c, int64_t n) {
  const int64_t R = head_rows(c, n);
  return slots_size(flow_slots(c, n)) + flow_head_acts_size(c.head, R) +
         flow_head_scratch_size(c.head, R) + (static_cast<size_t>(R) + kArenaAlign);
}

using IB = Generator::Impl::InferBuffers;
std::vector<Slot<IB>> infer_slots(const GeneratorConfig& c, int S, int L) {
  const int64_t N = int64_t{S} * L;
  return {{&IB::tokens, "tokens", {S, L, c.transformer.channels}}, {&IB::keep, "keep", {N}},
          {&IB::masked, "masked", {N}}, {&IB::text, "text", {S, c.transformer.condition}}};
}

using SB = Generator::Impl::SampleBuffers;
std::vector<Slot<SB>> sample_slots(const GeneratorConfig& c, int64_t M, int64_t R) {
  const int64_t D = c.head.channels;
  return {{&SB::x_rows, "x rows", {R, D}}, {&SB::z_rows, "z rows", {R, c.head.condition}},
          {&SB::t, "t", {1}},              {&SB::x, "x", {M, D}},
          {&SB::v1, "v1", {M, D}},         {&SB::x_pred, "x pred", {M, D}},
          {&SB::v_mix, "v guided", {M, D}}};
}

}  // namespace

Generator::Generator(Context& ctx, const GeneratorConfig& config, uint64_t seed)
    : ctx_(ctx), config_(config), impl_(std::make_unique<Impl>()) {
  config_.check();
  masked_transformer_declare(params_, kTransformerPrefix, config_.transformer);
  flow_head_declare(params_, kHeadPrefix, config_.head);
  params_.allocate(ctx);
  params_.zero_grads(ctx);
  Impl& m = *impl_;
  m.tp = masked_transformer_params(params_, kTransformerPrefix, config_.transformer, false);
  m.tg = masked_transformer_params(params_, kTransformerPrefix, config_.transformer, true);
  m.hp = flow_head_params(params_, kHeadPrefix, config_.head, false);
  m.hg = flow_head_params(params_, kHeadPrefix, config_.head, true);
  masked_transformer_init(ctx, params_, kTransformerPrefix, config_.transformer, seed);
  flow_head_init(ctx, params_, kHeadPrefix, config_.head, seed);
}

Generator::~Generator() = default;

int64_t Generator::transformer_parameters() const {
  int64_t n = 0;
  for (const auto& e : params_.entries())
    if (e.name.rfind(kTransformerPrefix, 0) == 0) n += shape_numel(e.shape);
  return n;
}

int64_t Generator::head_parameters() const { return params_.parameter_count() - transformer_parameters(); }

void Generator::forward(const GeneratorBatch& batch, uint64_t step_seed, bool train, const GeneratorShard& shard) {
  const int B = batch.batch, L = batch.length, D = config_.transformer.channels,
            C = config_.transformer.condition, K = config_.multiplier;
  require(B > 0 && L > 0, "generator forward: batch and length must be positive (got " +
                              std::to_string(B) + ", " + std::to_string(L) + ")");
  const size_t N = static_cast<size_t>(B) * L;
  require(batch.latents.size() == N * D,
          "generator forward: latents hold " + std::to_string(batch.latents.size()) +
              " values, expected [" + std::to_string(B) + ", " + std::to_string(L) + ", " +
              std::to_string(D) + "]");
  require(batch.text.size() == static_cast<size_t>(B) * C,
          "generator forward: text holds " + std::to_string(batch.text.size()) + " values, expected [" +
              std::to_string(B) + ", " + std::to_string(C) + "]");
  require(static_cast<int>(batch.lengths.size()) == B,
          "generator forward: " + std::to_string(batch.lengths.size()) + " lengths for a batch of " +
              std::to_string(B));
  Impl& m = *impl_;
  // The whole batch's mask (the batch itself, or the shard's global batch), and the shard's part.
  const bool whole = shard.lengths.empty();
  const int first = whole ? 0 : shard.first;
  require(whole || (first >= 0 && first + B <= static_cast<int>(shard.lengths.size()) &&
                    std::equal(batch.lengths.begin(), batch.lengths.end(), shard.lengths.begin() + first)),
          "generator forward: the batch's lengths are not samples [" + std::to_string(first) + ", " +
              std::to_string(first + B) + ") of its shard's global batch of " + std::to_string(shard.lengths.size()));
  require(shard.replicas >= 1, "generator forward: a shard needs a positive replica count");
  TrainingMask global = training_mask(config_, whole ? batch.lengths : shard.lengths, L, step_seed);
  const auto shard_rows = global.roles.begin() + int64_t(first) * L;
  const int64_t loss_before = std::count_if(global.roles.begin(), shard_rows, in_loss),
                loss_total = std::count_if(global.roles.begin(), global.roles.end(), in_loss);
  m.mask.roles.assign(shard_rows, shard_rows + int64_t(B) * L);
  m.mask.text_dropped.assign(global.text_dropped.begin() + first, global.text_dropped.begin() + first + B);
  if (B != m.batch || L != m.length) {
    const size_t elements = slots_size(train_slots(config_, B, L)) +
                            masked_transformer_acts_size(config_.transformer, B, L) +
                            masked_transformer_scratch_size(config_.transformer, B, L);
    Arena& arena = arena_for(ctx_, m.train_arena, elements, "generator.train");
    m.tb = slots_alloc(arena, train_slots(config_, B, L), "generator");
    m.t_acts = masked_transformer_acts(ctx_, arena, config_.transformer, B, L);
    m.t_scratch = masked_transformer_scratch(arena, config_.transformer, B, L);
    m.train_lengths = make_tensor(ctx_, {B}, "generator.lengths", DType::i32);
    m.batch = B;
    m.length = L;
  }
  // Host side of the corruption: the noise tokens' inputs, the keep and mask-token indicators,
  // and the loss tokens' rows and targets.
  const uint64_t noise_seed = philox::derive_seed(step_seed, kStreamCorruptNoise);
  std::vector<float> tokens(N * D, 0.0f), keep(N, 0.0f), masked(N, 0.0f), x1;
  std::vector<int32_t> loss_rows;
  for (size_t r = 0; r < N; ++r) {
    const TokenRole role = m.mask.roles[r];
    if (role == TokenRole::padding) continue;
    const auto latent = batch.latents.begin() + r * D;
    std::copy_n(latent, D, tokens.begin() + r * D);
    keep[r] = role == TokenRole::mask_token ? 0.0f : 1.0f;
    masked[r] = role == TokenRole::mask_token ? 1.0f : 0.0f;
    if (role == TokenRole::noise)  // drawn at the token's place in the whole batch
      for (int c = 0; c < D; ++c)
        tokens[r * D + c] = static_cast<float>(philox::normal(noise_seed, (size_t(first) * L + r) * D + c));
    if (in_loss(role)) {
      loss_rows.push_back(static_cast<int32_t>(r));
      x1.insert(x1.end(), latent, latent + D);
    }
  }
  const int64_t n = static_cast<int64_t>(loss_rows.size()), R = head_rows(config_, n);
  m.host_rows.clear();
  for (int k = 0; k < K; ++k) m.host_rows.insert(m.host_rows.end(), loss_rows.begin(), loss_rows.end());
  std::vector<float> loss_mask(R, 0.0f);
  std::fill_n(loss_mask.begin(), n * K, 1.0f);
  m.host_rows.resize(R, loss_rows[0]);  // padding rows read any valid token
  Arena& flow = arena_for(ctx_, m.flow_arena, flow_arena_size(config_, int64_t(N)), "generator.flow");
  m.fb = slots_alloc(flow, flow_slots(config_, n), "generator");
  m.h_acts = flow_head_acts(flow, config_.head, R);
  m.h_scratch = flow_head_scratch(flow, config_.head, R);
  m.rows = flow.alloc({R}, "generator loss rows", DType::i32);
  std::vector<float> text = batch.text;
  for (int b = 0; b < B; ++b)
    if (m.mask.text_dropped[b]) std::fill_n(text.begin() + size_t(b) * C, C, 0.0f);
  const TB& t = m.tb;
  const FB& f = m.fb;
  m.up_tokens(ctx_, t.tokens, tokens);
  m.up_keep(ctx_, t.keep, keep);
  m.up_masked(ctx_, t.masked, masked);
  m.up_text(ctx_, t.text, text);
  m.up_x1(ctx_, f.x1, x1);
  m.up_rows(ctx_, m.rows, m.host_rows);
  m.up_loss_mask(ctx_, f.loss_mask, loss_mask);
  m.up_lengths(ctx_, m.train_lengths, std::vector<int32_t>(batch.lengths.begin(), batch.lengths.end()));

  m.transformer_seed = philox::derive_seed(step_seed, kStreamTransformer);
  if (first > 0) m.transformer_seed = philox::derive_seed(m.transformer_seed, uint64_t(first));
  masked_transformer_forward(ctx_, config_.transformer, m.t_acts, m.tp, t.tokens, t.keep, t.masked,
                             t.text, m.train_lengths, train, m.transformer_seed);
  // The diffusion batch multiplier: K copies of every loss token's condition and target; head
  // row k n + i is loss token i's copy k; rows from K n on are padding.
  const Tensor z = m.t_acts.out().reshaped({int64_t(N), config_.transformer.width});
  ops::embedding_forward(ctx_, f.z_rep, z, m.rows, m.host_rows);
  for (int k = 0; k < K; ++k) copy(ctx_, f.x1_rep.slice(k * n, n), f.x1);
  if (R > n * K) fill(ctx_, f.x1_rep.slice(n * K, R - n * K), 0.0f);
  // Flow times and noise of the whole batch's head rows: copy k of its loss token i is row
  // k n_total + i, so the shard's tokens (from loss_before on) draw K runs of n; the padding rows
  // draw from the end of the whole batch's rows (any finite values: they are out of the loss).
  const uint64_t time_seed = philox::derive_seed(step_seed, kStreamFlowTime),
                 flow_noise_seed = philox::derive_seed(step_seed, kStreamFlowNoise);
  for (int k = 0; k <= K; ++k) {
    const int64_t rows = k < K ? n : R - n * K, at = k < K ? k * loss_total + loss_before : K * loss_total;
    if (rows == 0) continue;
    ops::uniform_noise(ctx_, f.t.slice(k * n, rows), time_seed, uint64_t(at), 0.0f, 1.0f);
    ops::gaussian_noise(ctx_, f.x0.slice(k * n, rows), flow_noise_seed, uint64_t(at) * D, 0.0f, 1.0f);
  }
  // u = x1 - x0; x_t = x0 + t u (= t x1 + (1 - t) x0).
  copy(ctx_, f.u, f.x1_rep);
  ops::axpy(ctx_, f.u, f.x0, -1.0f);
  ops::linear_forward(ctx_, f.t_wide, column(f.t), m.t_acts.ones, Tensor());
  ops::mul_forward(ctx_, f.x_t, f.t_wide, f.u);
  ops::add_forward(ctx_, f.x_t, f.x_t, f.x0);
  flow_head_forward(ctx_, config_.head, m.h_acts, m.hp, f.x_t, f.t, f.z_rep);
  ops::regression_loss_forward(ctx_, ops::Regression::mse, t.loss, m.h_acts.v, f.u, f.loss_mask);
  m.loss_scale = static_cast<float>(double(shard.replicas) * double(n) / double(loss_total));
  if (m.loss_scale != 1.0f) ops::scale_forward(ctx_, t.loss, t.loss, m.loss_scale);
  m.has_forward = true;
}

Tensor Generator::loss() const {
  require(impl_->has_forward, "generator: loss() needs a forward() first");
  return impl_->tb.loss;
}

float Generator::read_loss() const { return download(ctx_, loss())[0]; }

const TrainingMask& Generator::last_mask() const {
  require(impl_->has_forward, "generator: last_mask() needs a forward() first");
  return impl_->mask;
}

void Generator::backward() {
  Impl& m = *impl_;
  require(m.has_forward, "generator: backward() needs a forward() first");
  const TB& t = m.tb;
  const FB& f = m.fb;
  ops::regression_loss_backward(ctx_, ops::Regression::mse, f.d_v, m.h_acts.v, f.u, f.loss_mask,
                                1.0f, m.loss_scale);
  flow_head_backward(ctx_, config_.head, f.d_z_rep, m.hg, m.h_scratch, f.d_v, m.h_acts, m.hp,
                     f.x_t, f.t, f.z_rep);
  // The gather's backward sums the K copies of each loss token (padding rows carry zero); the
  // other tokens get zero.
  const Tensor d_z = t.d_z.reshaped({int64_t{m.batch} * m.length, config_.transformer.width});
  fill(ctx_, d_z, 0.0f);
  ops::embedding_backward(ctx_, d_z, f.d_z_rep, m.rows);
  masked_transformer_backward(ctx_, config_.transformer, m.tg, m.t_scratch, t.d_z, m.t_acts, m.tp,
                              t.masked, t.text, m.train_lengths, true, m.transformer_seed);
}

Tensor Generator::condition_tokens(const Tensor& tokens, const std::vector<uint8_t>& masked,
                                   const std::vector<int>& lengths, const std::vector<float>& text,
                                   bool guidance) {
  const int D = config_.transformer.channels, C = config_.transformer.condition;
  require(tokens.rank() == 3 && tokens.dim(2) == D,
          "generator condition_tokens: tokens '" + tokens.name + "' " + shape_string(tokens.shape) +
              " must be [B, L, " + std::to_string(D) + "]");
  const int B = static_cast<int>(tokens.dim(0)), L = static_cast<int>(tokens.dim(1));
  const size_t N = static_cast<size_t>(B) * L;
  require(masked.size() == N && static_cast<int>(lengths.size()) == B &&
              text.size() == static_cast<size_t>(B) * C,
          "generator condition_tokens: masked, lengths and text must hold B L, B and B " +
              std::to_string(C) + " values for B = " + std::to_string(B) + ", L = " + std::to_string(L));
  for (int len : lengths)
    require(len >= 1 && len <= L, "generator condition_tokens: length " + std::to_string(len) +
                                      " outside [1, " + std::to_string(L) + "]");
  const int S = guidance ? 2 * B : B;
  Impl& m = *impl_;
  if (S != m.infer_samples || L != m.infer_length) {
    const size_t elements = slots_size(infer_slots(config_, S, L)) +
                            masked_transformer_acts_size(config_.transformer, S, L);
    Arena& arena = arena_for(ctx_, m.infer_arena, elements, "generator.inference");
    m.ib = slots_alloc(arena, infer_slots(config_, S, L), "generator inference");
    m.i_acts = masked_transformer_acts(ctx_, arena, config_.transformer, S, L);
    m.infer_lengths = make_tensor(ctx_, {S}, "generator.inference.lengths", DType::i32);
    m.infer_samples = S;
    m.infer_length = L;
  }
  std::vector<float> keep(N * (S / B)), mask_in(keep.size()), cond(size_t(S) * C, 0.0f);
  std::vector<int32_t> lens(S);
  for (int s = 0; s < S; ++s) {
    const int b = s % B;
    lens[s] = lengths[b];
    for (int l = 0; l < L; ++l) {
      const size_t r = size_t(b) * L + l;
      const bool valid = l < lengths[b];
      keep[size_t(s) * L + l] = valid && !masked[r] ? 1.0f : 0.0f;
      mask_in[size_t(s) * L + l] = valid && masked[r] ? 1.0f : 0.0f;
    }
  }
  std::copy(text.begin(), text.end(), cond.begin());  // the unconditional half stays zero
  for (int half = 0; half < S / B; ++half) copy(ctx_, m.ib.tokens.slice(half * B, B), tokens);
  upload(ctx_, m.ib.keep, keep);
  upload(ctx_, m.ib.masked, mask_in);
  upload(ctx_, m.ib.text, cond);
  upload(ctx_, m.infer_lengths, lens);
  masked_transformer_forward(ctx_, config_.transformer, m.i_acts, m.tp, m.ib.tokens, m.ib.keep,
                             m.ib.masked, m.ib.text, m.infer_lengths, false, 0);
  return m.i_acts.out();
}

namespace {

// The head pass behind velocity(): rows [0, M) conditional, [M, 2M) unconditional when guided.
Tensor guided_velocity(Context& ctx, const GeneratorConfig& config, Generator::Impl& m,
                       const Tensor& x, float t, float scale) {
  const int64_t M = m.sample_tokens;
  copy(ctx, m.sb.x_rows.slice(0, M), x);
  if (m.sample_guided) copy(ctx, m.sb.x_rows.slice(M, M), x);
  fill(ctx, m.sb.t, t);  // one t for every row: the head's time MLP runs once per call
  flow_head_forward(ctx, config.head, m.f_acts, m.hp, m.sb.x_rows, m.sb.t, m.sb.z_rows);
  if (!m.sample_guided) return m.f_acts.v;
  const Tensor v_c = m.f_acts.v.slice(0, M), v_u = m.f_acts.v.slice(M, M);
  copy(ctx, m.sb.v_mix, v_u);
  ops::axpy(ctx, m.sb.v_mix, v_c, scale);
  ops::axpy(ctx, m.sb.v_mix, v_u, -scale);
  return m.sb.v_mix;
}

void prepare_sampling(Context& ctx, const GeneratorConfig& config, Generator::Impl& m,
                      const Tensor& z_cond, const Tensor& z_uncond) {
  const int64_t W = config.head.condition;
  require(z_cond.rank() == 2 && z_cond.dim(1) == W && z_cond.dim(0) > 0,
          "generator sampling: z_cond '" + z_cond.name + "' " + shape_string(z_cond.shape) +
              " must be [M, " + std::to_string(W) + "]");
  if (!z_uncond.empty()) require_shape(z_uncond, z_cond.shape, "generator sampling");
  const int64_t M = z_cond.dim(0);
  const bool guided = !z_uncond.empty();
  const int64_t R = guided ? 2 * M : M;
  if (M != m.sample_tokens || guided != m.sample_guided) {
    const size_t elements = slots_size(sample_slots(config, M, R)) +
                            flow_head_acts_size(config.head, R, FlowHeadKeep::forward_only);
    Arena& arena = arena_for(ctx, m.sample_arena, elements, "generator.sampling");
    m.sb = slots_alloc(arena, sample_slots(config, M, R), "generator sampling");
    m.f_acts = flow_head_acts(arena, config.head, R, FlowHeadKeep::forward_only);
    m.sample_tokens = M;
    m.sample_guided = guided;
  }
  copy(ctx, m.sb.z_rows.slice(0, M), z_cond);
  if (guided) copy(ctx, m.sb.z_rows.slice(M, M), z_uncond);
}

}  // namespace

Tensor Generator::velocity(const Tensor& x, float t, const Tensor& z_cond, const Tensor& z_uncond,
                           float guidance_scale) {
  prepare_sampling(ctx_, config_, *impl_, z_cond, z_uncond);
  require_shape(x, {z_cond.dim(0), config_.head.channels}, "generator velocity");
  return guided_velocity(ctx_, config_, *impl_, x, t, guidance_scale);
}

Tensor Generator::sample_flow(const Tensor& z_cond, const Tensor& z_uncond, const Tensor& noise,
                              const FlowSampling& sampling) {
  require(sampling.steps >= 1, "generator sample_flow: steps must be >= 1, got " +
                                   std::to_string(sampling.steps));
  prepare_sampling(ctx_, config_, *impl_, z_cond, z_uncond);
  require_shape(noise, {z_cond.dim(0), config_.head.channels}, "generator sample_flow");
  Impl& m = *impl_;
  const SB& s = m.sb;
  const float dt = 1.0f / static_cast<float>(sampling.steps), scale = sampling.guidance_scale;
  copy(ctx_, s.x, noise);
  for (int i = 0; i < sampling.steps; ++i) {
    const float t = static_cast<float>(i) * dt;
    const Tensor v = guided_velocity(ctx_, config_, m, s.x, t, scale);
    if (sampling.solver == OdeSolver::euler) {
      ops::axpy(ctx_, s.x, v, dt);
      continue;
    }
    // Heun: the trapezoid of the velocities at both ends of an Euler step.
    copy(ctx_, s.v1, v);
    copy(ctx_, s.x_pred, s.x);
    ops::axpy(ctx_, s.x_pred, s.v1, dt);
    const Tensor v2 = guided_velocity(ctx_, config_, m, s.x_pred, t + dt, scale);
    ops::axpy(ctx_, s.x, s.v1, 0.5f * dt);
    ops::axpy(ctx_, s.x, v2, 0.5f * dt);
  }
  return s.x;
}

}  // namespace coamd::models
