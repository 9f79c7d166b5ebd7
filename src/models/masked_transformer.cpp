#include "models/masked_transformer.h"

#include "models/slots.h"
#include "ops/dropout.h"
#include "ops/elementwise.h"
#include "ops/linear.h"
#include "ops/philox.h"
#include "ops/sinusoidal.h"
#include "runtime/error.h"

namespace coamd::models {
namespace {

void check_config(const MaskedTransformerConfig& c) {
  require(c.channels > 0 && c.width > 0 && c.layers > 0 && c.condition > 0,
          "masked_transformer: channels, width, layers and condition must be positive (got " +
              std::to_string(c.channels) + ", " + std::to_string(c.width) + ", " +
              std::to_string(c.layers) + ", " + std::to_string(c.condition) + ")");
  for (float p : {c.dropout, c.attention_dropout, c.residual_dropout})
    require(p >= 0 && p < 1,
            "masked_transformer: dropout, attention_dropout and residual_dropout must be in [0, 1)");
}

std::string layer_prefix(const std::string& prefix, int l) {
  return prefix + "block" + std::to_string(l) + ".";
}

std::vector<Slot<MaskedTransformerParams>> param_slots(const MaskedTransformerConfig& c) {
  const int64_t D = c.channels, W = c.width, C = c.condition;
  using P = MaskedTransformerParams;
  return {{&P::mask_token, "mask_token", {D}},
          {&P::in_w, "input.weight", {W, D}}, {&P::in_b, "input.bias", {W}},
          {&P::cond_w, "cond.weight", {W, C}}, {&P::cond_b, "cond.bias", {W}}};
}

std::vector<Slot<MaskedTransformerActs>> act_slots(const MaskedTransformerConfig& c, int B,
                                                        int L) {
  const int64_t N = int64_t{B} * L, D = c.channels, W = c.width;
  using A = MaskedTransformerActs;
  return {{&A::ones, "ones", {D, 1}},           {&A::keep_wide, "keep", {N, D}},
          {&A::mask_part, "mask part", {N, D}}, {&A::x_in, "x_in", {B, L, D}},
          {&A::positions, "positions", {B, L, W}}, {&A::h_in, "h_in", {B, L, W}},
          {&A::h, "h", {B, L, W}},              {&A::c, "c", {B, W}}};
}

std::vector<Slot<MaskedTransformerScratch>> scratch_slots(const MaskedTransformerConfig& c,
                                                               int B, int L) {
  const int64_t D = c.channels, W = c.width;
  using S = MaskedTransformerScratch;
  return {{&S::d_h, "d_h", {B, L, W}}, {&S::d_c, "d_c", {B, W}}, {&S::d_c_part, "d_c part", {B, W}},
          {&S::d_x_in, "d_x_in", {B, L, D}}};
}

// A per-token 0/1 vector [N] as the single input column of a broadcasting Linear: Linear with
// weight [D, 1] and input [N, 1] is the outer product, rows scaled by the vector.
Tensor column(const Tensor& t) { return t.reshaped({t.numel(), 1}); }

}  // namespace

void masked_transformer_declare(ParamStore& store, const std::string& prefix,
                                const MaskedTransformerConfig& config) {
  check_config(config);
  slots_declare(store, prefix, param_slots(config));
  for (int l = 0; l < config.layers; ++l)
    transformer_block_declare(store, layer_prefix(prefix, l), config.block(true));
}

MaskedTransformerParams masked_transformer_params(const ParamStore& store, const std::string& prefix,
                                                  const MaskedTransformerConfig& config, bool grads) {
  check_config(config);
  MaskedTransformerParams p = slots_params(store, prefix, param_slots(config), grads);
  for (int l = 0; l < config.layers; ++l)
    p.blocks.push_back(transformer_block_params(store, layer_prefix(prefix, l), grads));
  return p;
}

void masked_transformer_init(Context& ctx, const ParamStore& store, const std::string& prefix,
                             const MaskedTransformerConfig& config, uint64_t seed) {
  const MaskedTransformerParams p = masked_transformer_params(store, prefix, config, false);
  // Each weight draws the stream segment at its own offset in the store.
  const auto normal = [&](const Tensor& w) {
    ops::gaussian_noise(ctx, w, seed, static_cast<uint64_t>(w.offset), 0.0f, 0.02f);
  };
  normal(p.in_w);
  normal(p.cond_w);
  for (const Tensor* t : {&p.mask_token, &p.in_b, &p.cond_b}) fill(ctx, *t, 0.0f);
  for (const TransformerBlockParams& b : p.blocks) {
    for (const Tensor* w : {&b.q_w, &b.k_w, &b.v_w, &b.o_w, &b.fc1_w, &b.fc2_w}) normal(*w);
    for (const Tensor* t : {&b.ada_w, &b.ada_b, &b.q_b, &b.k_b, &b.v_b, &b.o_b, &b.fc1_b, &b.fc2_b})
      fill(ctx, *t, 0.0f);
  }
}

size_t masked_transformer_acts_size(const MaskedTransformerConfig& config, int batch, int length) {
  check_config(config);
  return slots_size(act_slots(config, batch, length)) +
         static_cast<size_t>(config.layers) *
             transformer_block_acts_size(config.block(true), batch, length);
}

size_t masked_transformer_scratch_size(const MaskedTransformerConfig& config, int batch, int length) {
  check_config(config);
  return slots_size(scratch_slots(config, batch, length)) +
         transformer_block_scratch_size(config.block(true), batch, length);
}

MaskedTransformerActs masked_transformer_acts(Context& ctx, Arena& arena,
                                              const MaskedTransformerConfig& config, int batch,
                                              int length) {
  check_config(config);
  require(batch > 0 && length > 0, "masked_transformer: batch and length must be positive (got " +
                                       std::to_string(batch) + ", " + std::to_string(length) + ")");
  MaskedTransformerActs a = slots_alloc(arena, act_slots(config, batch, length), "masked_transformer");
  for (int l = 0; l < config.layers; ++l)
    a.blocks.push_back(transformer_block_acts(arena, config.block(true), batch, length));
  fill(ctx, a.ones, 1.0f);
  const Tensor first = a.positions.slice(0, 1).reshaped({length, config.width});
  ops::sinusoidal_positions(ctx, first);
  for (int b = 1; b < batch; ++b) copy(ctx, a.positions.slice(b, 1), a.positions.slice(0, 1));
  return a;
}

MaskedTransformerScratch masked_transformer_scratch(Arena& arena, const MaskedTransformerConfig& config,
                                                    int batch, int length) {
  check_config(config);
  MaskedTransformerScratch s = slots_alloc(arena, scratch_slots(config, batch, length), "masked_transformer");
  s.block = transformer_block_scratch(arena, config.block(true), batch, length);
  return s;
}

uint64_t masked_transformer_layer_seed(uint64_t seed, int layer) {
  return ops::philox::derive_seed(seed, static_cast<uint64_t>(layer));
}

void masked_transformer_forward(Context& ctx, const MaskedTransformerConfig& config,
                                const MaskedTransformerActs& a, const MaskedTransformerParams& p,
                                const Tensor& tokens, const Tensor& keep, const Tensor& masked,
                                const Tensor& text, const Tensor& lengths, bool train,
                                uint64_t seed) {
  check_config(config);
  const int64_t B = a.h.dim(0), L = a.h.dim(1);
  require_shape(tokens, a.x_in.shape, "masked_transformer_forward");
  for (const Tensor* t : {&keep, &masked}) require_shape(*t, {B * L}, "masked_transformer_forward");
  require_shape(text, {B, config.condition}, "masked_transformer_forward");
  require(static_cast<int>(p.blocks.size()) == config.layers &&
              static_cast<int>(a.blocks.size()) == config.layers,
          "masked_transformer_forward: activations or parameters of another number of layers");
  const Tensor x_rows = a.x_in.reshaped({B * L, config.channels});
  ops::linear_forward(ctx, a.keep_wide, column(keep), a.ones, Tensor());
  ops::linear_forward(ctx, a.mask_part, column(masked), column(p.mask_token), Tensor());
  ops::mul_forward(ctx, x_rows, a.keep_wide, tokens);
  ops::add_forward(ctx, x_rows, x_rows, a.mask_part);
  ops::linear_forward(ctx, a.h_in, a.x_in, p.in_w, p.in_b);
  ops::add_forward(ctx, a.h_in, a.h_in, a.positions);
  ops::dropout_forward(ctx, a.h, a.h_in, train ? config.dropout : 0.0f, seed, 0);
  ops::linear_forward(ctx, a.c, text, p.cond_w, p.cond_b);
  const TransformerBlockConfig block = config.block(train);
  for (int l = 0; l < config.layers; ++l)
    transformer_block_forward(ctx, block, a.blocks[l], p.blocks[l], l == 0 ? a.h : a.blocks[l - 1].out,
                              a.c, lengths, masked_transformer_layer_seed(seed, l));
}

void masked_transformer_backward(Context& ctx, const MaskedTransformerConfig& config,
                                 const MaskedTransformerParams& g,
                                 const MaskedTransformerScratch& s, const Tensor& d_out,
                                 const MaskedTransformerActs& a, const MaskedTransformerParams& p,
                                 const Tensor& masked, const Tensor& text, const Tensor& lengths,
                                 bool train, uint64_t seed) {
  check_config(config);
  require_shape(d_out, a.h.shape, "masked_transformer_backward");
  const TransformerBlockConfig block = config.block(train);
  // s.d_h carries the stack's gradient down (the block backward allows d_x == d_y); each layer's
  // share of the condition's gradient is summed in s.d_c.
  for (int l = config.layers - 1; l >= 0; --l) {
    const Tensor& d_c = l == config.layers - 1 ? s.d_c : s.d_c_part;
    transformer_block_backward(ctx, block, s.d_h, d_c, g.blocks[l], s.block,
                               l == config.layers - 1 ? d_out : s.d_h, a.blocks[l], p.blocks[l],
                               l == 0 ? a.h : a.blocks[l - 1].out, a.c, lengths,
                               masked_transformer_layer_seed(seed, l));
    if (l != config.layers - 1) ops::axpy(ctx, s.d_c, s.d_c_part, 1.0f);
  }
  ops::linear_backward(ctx, Tensor(), g.cond_w, g.cond_b, s.d_c, text, p.cond_w);
  ops::dropout_backward(ctx, s.d_h, s.d_h, train ? config.dropout : 0.0f, seed, 0);
  ops::linear_backward(ctx, s.d_x_in, g.in_w, g.in_b, s.d_h, a.x_in, p.in_w);
  ops::linear_backward(ctx, Tensor(), column(g.mask_token), Tensor(),
                       s.d_x_in.reshaped({a.mask_part.dim(0), config.channels}), column(masked),
                       column(p.mask_token));
}

}  // namespace coamd::models
