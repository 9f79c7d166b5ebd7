#include "models/transformer_block.h"

#include <vector>

#include "ops/activation.h"
#include "ops/attention.h"
#include "ops/dropout.h"
#include "ops/elementwise.h"
#include "ops/layernorm.h"
#include "ops/linear.h"
#include "ops/modulate.h"
#include "ops/philox.h"
#include "models/slots.h"
#include "runtime/error.h"

namespace coamd::models {
namespace {

using ops::Activation;

void check_config(const TransformerBlockConfig& config) {
  require(config.width > 0 && config.heads > 0 && config.ffn > 0 &&
              config.width % config.heads == 0,
          "transformer_block: width " + std::to_string(config.width) + " is not a positive multiple of " +
              std::to_string(config.heads) + " heads (ffn " + std::to_string(config.ffn) + ")");
  require(config.residual_dropout >= 0 && config.residual_dropout < 1,
          "transformer_block: residual_dropout " + std::to_string(config.residual_dropout) +
              " is outside [0, 1)");
}

ops::AttentionShape attention_shape(const TransformerBlockConfig& config, int batch, int length) {
  return {batch, length, config.heads, config.head_dim(), 0};
}

// Parameter names and shapes in declaration order, matched to the struct's members.
using ParamSlot = Slot<TransformerBlockParams>;

std::vector<ParamSlot> param_slots(const TransformerBlockConfig& config) {
  const int64_t W = config.width, F = config.ffn;
  using P = TransformerBlockParams;
  return {{&P::ada_w, "adaln.weight", {6 * W, W}}, {&P::ada_b, "adaln.bias", {6 * W}},
          {&P::q_w, "q.weight", {W, W}},           {&P::q_b, "q.bias", {W}},
          {&P::k_w, "k.weight", {W, W}},           {&P::k_b, "k.bias", {W}},
          {&P::v_w, "v.weight", {W, W}},           {&P::v_b, "v.bias", {W}},
          {&P::o_w, "out.weight", {W, W}},         {&P::o_b, "out.bias", {W}},
          {&P::fc1_w, "fc1.weight", {F, W}},       {&P::fc1_b, "fc1.bias", {F}},
          {&P::fc2_w, "fc2.weight", {W, F}},       {&P::fc2_b, "fc2.bias", {W}}};
}

std::vector<Slot<TransformerBlockActs>> act_slots(const TransformerBlockConfig& config,
                                                       int batch, int length) {
  const int64_t B = batch, L = length, W = config.width, F = config.ffn;
  const Shape tokens{B, L, W}, stats{B * L}, hidden{B, L, F};
  const auto workspace = static_cast<int64_t>(ops::attention_workspace_size(
      attention_shape(config, batch, length), config.attention_dropout));
  using A = TransformerBlockActs;
  return {{&A::s, "silu(c)", {B, W}},
          {&A::ada, "adaln", {B, 6 * W}},
          {&A::mean1, "mean1", stats},
          {&A::rstd1, "rstd1", stats},
          {&A::h1, "h1", tokens},
          {&A::q, "q", tokens},
          {&A::k, "k", tokens},
          {&A::v, "v", tokens},
          {&A::att, "attention", tokens},
          {&A::probs, "probs", {B, config.heads, L, L}},
          {&A::o, "o", tokens},
          {&A::x1, "x1", tokens},
          {&A::mean2, "mean2", stats},
          {&A::rstd2, "rstd2", stats},
          {&A::h2, "h2", tokens},
          {&A::f1, "fc1", hidden},
          {&A::g1, "gelu", hidden},
          {&A::f2, "fc2", tokens},
          {&A::out, "out", tokens},
          {&A::workspace, "attention workspace", {workspace}}};
}

std::vector<Slot<TransformerBlockScratch>> scratch_slots(const TransformerBlockConfig& config,
                                                              int batch, int length) {
  const int64_t B = batch, L = length, W = config.width, F = config.ffn;
  const Shape tokens{B, L, W}, hidden{B, L, F};
  using S = TransformerBlockScratch;
  return {{&S::d_f2, "d_fc2", tokens},  {&S::d_g1, "d_gelu", hidden},     {&S::d_f1, "d_fc1", hidden},
          {&S::d_h, "d_h", tokens},     {&S::d_proj, "d_proj", tokens},   {&S::d_x1, "d_x1", tokens},
          {&S::d_o, "d_o", tokens},     {&S::d_att, "d_att", tokens},
          {&S::d_q, "d_q", tokens},     {&S::d_k, "d_k", tokens},         {&S::d_v, "d_v", tokens},
          {&S::d_ada, "d_adaln", {B, 6 * W}}, {&S::d_s, "d_silu(c)", {B, W}}};
}

// Chunk j of the [B, 6W] adaLN projection (or its gradient), read in place with row stride 6W.
Tensor chunk(const Tensor& ada, const TransformerBlockConfig& config, int j) {
  return ada.view(static_cast<size_t>(j) * config.width, {ada.dim(0), config.width},
                  ada.name + " chunk " + std::to_string(j));
}

// Chunks j (shift) and j + 1 (scale) of the adaLN projection (or its gradient) as the modulation
// of a layernorm.
ops::Modulation modulation(const Tensor& ada, const TransformerBlockConfig& config, int j) {
  return {chunk(ada, config, j), chunk(ada, config, j + 1), 6 * int64_t{config.width}};
}

}  // namespace

uint64_t transformer_block_residual_seed(uint64_t seed) { return ops::philox::derive_seed(seed, 0); }

void transformer_block_declare(ParamStore& store, const std::string& prefix,
                               const TransformerBlockConfig& config) {
  check_config(config);
  slots_declare(store, prefix, param_slots(config));
}

TransformerBlockParams transformer_block_params(const ParamStore& store, const std::string& prefix,
                                                bool grads) {
  // Shapes are the store's own; the config only names the members.
  return slots_params(store, prefix, param_slots(TransformerBlockConfig{}), grads);
}

size_t transformer_block_acts_size(const TransformerBlockConfig& config, int batch, int length) {
  check_config(config);
  return slots_size(act_slots(config, batch, length));
}

size_t transformer_block_scratch_size(const TransformerBlockConfig& config, int batch, int length) {
  check_config(config);
  return slots_size(scratch_slots(config, batch, length));
}

TransformerBlockActs transformer_block_acts(Arena& arena, const TransformerBlockConfig& config,
                                            int batch, int length) {
  check_config(config);
  return slots_alloc(arena, act_slots(config, batch, length), "transformer_block");
}

TransformerBlockScratch transformer_block_scratch(Arena& arena,
                                                  const TransformerBlockConfig& config, int batch,
                                                  int length) {
  check_config(config);
  return slots_alloc(arena, scratch_slots(config, batch, length), "transformer_block");
}

void transformer_block_forward(Context& ctx, const TransformerBlockConfig& config,
                               const TransformerBlockActs& a, const TransformerBlockParams& p,
                               const Tensor& x, const Tensor& c, const Tensor& lengths,
                               uint64_t seed) {
  check_config(config);
  const int batch = static_cast<int>(a.out.dim(0)), length = static_cast<int>(a.out.dim(1));
  require_shape(x, a.out.shape, "transformer_block_forward");
  require_shape(c, a.s.shape, "transformer_block_forward");
  const int64_t stride = 6 * config.width;
  ops::activation_forward(ctx, Activation::silu, a.s, c);
  ops::linear_forward(ctx, a.ada, a.s, p.ada_w, p.ada_b);
  ops::layernorm_forward(ctx, a.h1, a.mean1, a.rstd1, x, modulation(a.ada, config, 0), config.eps);
  ops::linear_forward(ctx, a.q, a.h1, p.q_w, p.q_b);
  ops::linear_forward(ctx, a.k, a.h1, p.k_w, p.k_b);
  ops::linear_forward(ctx, a.v, a.h1, p.v_w, p.v_b);
  ops::attention_forward(ctx, attention_shape(config, batch, length), a.att, a.probs, a.workspace,
                         a.q, a.k, a.v, lengths, config.attention_dropout, seed);
  ops::linear_forward(ctx, a.o, a.att, p.o_w, p.o_b);
  // In place: the gate's backward needs the dropped output, the out-projection's backward only att.
  ops::dropout_forward(ctx, a.o, a.o, config.residual_dropout,
                       transformer_block_residual_seed(seed), 0);
  ops::gate_residual_forward(ctx, a.x1, x, a.o, chunk(a.ada, config, 2), stride);
  ops::layernorm_forward(ctx, a.h2, a.mean2, a.rstd2, a.x1, modulation(a.ada, config, 3),
                         config.eps);
  ops::linear_forward(ctx, a.f1, a.h2, p.fc1_w, p.fc1_b);
  ops::activation_forward(ctx, Activation::gelu, a.g1, a.f1);
  ops::linear_forward(ctx, a.f2, a.g1, p.fc2_w, p.fc2_b);
  ops::gate_residual_forward(ctx, a.out, a.x1, a.f2, chunk(a.ada, config, 5), stride);
}

void transformer_block_backward(Context& ctx, const TransformerBlockConfig& config,
                                const Tensor& d_x, const Tensor& d_c,
                                const TransformerBlockParams& g, const TransformerBlockScratch& s,
                                const Tensor& d_y, const TransformerBlockActs& a,
                                const TransformerBlockParams& p, const Tensor& x, const Tensor& c,
                                const Tensor& lengths, uint64_t seed) {
  check_config(config);
  const int batch = static_cast<int>(a.out.dim(0)), length = static_cast<int>(a.out.dim(1));
  for (const Tensor* t : {&d_x, &d_y, &x}) require_shape(*t, a.out.shape, "transformer_block_backward");
  for (const Tensor* t : {&d_c, &c}) require_shape(*t, a.s.shape, "transformer_block_backward");
  const int64_t stride = 6 * config.width;
  // MLP branch: out = x1 + gate_m * fc2(gelu(fc1(h2))).
  ops::gate_residual_backward(ctx, s.d_f2, chunk(s.d_ada, config, 5), d_y, a.f2,
                              chunk(a.ada, config, 5), stride);
  ops::linear_backward(ctx, s.d_g1, g.fc2_w, g.fc2_b, s.d_f2, a.g1, p.fc2_w);
  ops::activation_backward(ctx, Activation::gelu, s.d_f1, s.d_g1, a.f1);
  ops::linear_backward(ctx, s.d_h, g.fc1_w, g.fc1_b, s.d_f1, a.h2, p.fc1_w);
  // d_x1 = the MLP branch's gradient through LN2 + d_y along the skip connection.
  ops::layernorm_backward(ctx, s.d_x1, modulation(s.d_ada, config, 3), s.d_h, a.x1, a.mean2,
                          a.rstd2, modulation(a.ada, config, 3), d_y);
  // Attention branch: x1 = x + gate_a * Dropout(O(attention(Q h1, K h1, V h1))).
  ops::gate_residual_backward(ctx, s.d_o, chunk(s.d_ada, config, 2), s.d_x1, a.o,
                              chunk(a.ada, config, 2), stride);
  ops::dropout_backward(ctx, s.d_o, s.d_o, config.residual_dropout,
                        transformer_block_residual_seed(seed), 0);
  ops::linear_backward(ctx, s.d_att, g.o_w, g.o_b, s.d_o, a.att, p.o_w);
  ops::attention_backward(ctx, attention_shape(config, batch, length), s.d_q, s.d_k, s.d_v,
                          a.workspace, s.d_att, a.q, a.k, a.v, a.probs, lengths,
                          config.attention_dropout, seed);
  ops::linear_backward(ctx, s.d_h, g.q_w, g.q_b, s.d_q, a.h1, p.q_w);
  ops::linear_backward(ctx, s.d_proj, g.k_w, g.k_b, s.d_k, a.h1, p.k_w);
  ops::axpy(ctx, s.d_h, s.d_proj, 1.0f);
  ops::linear_backward(ctx, s.d_proj, g.v_w, g.v_b, s.d_v, a.h1, p.v_w);
  ops::axpy(ctx, s.d_h, s.d_proj, 1.0f);
  ops::layernorm_backward(ctx, d_x, modulation(s.d_ada, config, 0), s.d_h, x, a.mean1, a.rstd1,
                          modulation(a.ada, config, 0), s.d_x1);
  // Conditioning: ada = Linear(SiLU(c)).
  ops::linear_backward(ctx, s.d_s, g.ada_w, g.ada_b, s.d_ada, a.s, p.ada_w);
  ops::activation_backward(ctx, Activation::silu, d_c, s.d_s, c);
}

}  // namespace coamd::models
