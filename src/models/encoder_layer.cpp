#include "models/encoder_layer.h"

#include <vector>

#include "models/slots.h"
#include "ops/activation.h"
#include "ops/attention.h"
#include "ops/dropout.h"
#include "ops/elementwise.h"
#include "ops/layernorm.h"
#include "ops/linear.h"
#include "runtime/error.h"

namespace coamd::models {
namespace {

using ops::Activation;

// Dropout sites in forward order.
enum Site { kAttention = 0, kAttentionOut = 1, kFfnHidden = 2, kFfnOut = 3 };

void check_config(const EncoderLayerConfig& c) {
  require(c.width > 0 && c.heads > 0 && c.ffn > 0 && c.width % c.heads == 0,
          "encoder_layer: width " + std::to_string(c.width) + " is not a positive multiple of " +
              std::to_string(c.heads) + " heads (ffn " + std::to_string(c.ffn) + ")");
  require(c.dropout >= 0 && c.dropout < 1, "encoder_layer: dropout must be in [0, 1)");
}

ops::AttentionShape attention_shape(const EncoderLayerConfig& c, int batch, int length) {
  return {batch, length, c.heads, c.head_dim(), 3 * int64_t{c.width}};
}

std::vector<Slot<EncoderLayerParams>> param_slots(const EncoderLayerConfig& c) {
  const int64_t W = c.width, F = c.ffn;
  using P = EncoderLayerParams;
  return {{&P::in_w, "in_proj.weight", {3 * W, W}}, {&P::in_b, "in_proj.bias", {3 * W}},
          {&P::out_w, "out_proj.weight", {W, W}},   {&P::out_b, "out_proj.bias", {W}},
          {&P::norm1_w, "norm1.weight", {W}},       {&P::norm1_b, "norm1.bias", {W}},
          {&P::fc1_w, "linear1.weight", {F, W}},    {&P::fc1_b, "linear1.bias", {F}},
          {&P::fc2_w, "linear2.weight", {W, F}},    {&P::fc2_b, "linear2.bias", {W}},
          {&P::norm2_w, "norm2.weight", {W}},       {&P::norm2_b, "norm2.bias", {W}}};
}

std::vector<Slot<EncoderLayerActs>> act_slots(const EncoderLayerConfig& c, int batch, int length) {
  const int64_t B = batch, L = length, W = c.width, F = c.ffn;
  const Shape tokens{B, L, W}, stats{B * L}, hidden{B, L, F};
  const auto workspace = static_cast<int64_t>(
      ops::attention_workspace_size(attention_shape(c, batch, length), c.dropout));
  using A = EncoderLayerActs;
  return {{&A::qkv, "qkv", {B, L, 3 * W}},
          {&A::att, "attention", tokens},
          {&A::probs, "probs", {B, c.heads, L, L}},
          {&A::o, "out_proj", tokens},
          {&A::r1, "residual1", tokens},
          {&A::mean1, "mean1", stats},
          {&A::rstd1, "rstd1", stats},
          {&A::x1, "norm1", tokens},
          {&A::f1, "linear1", hidden},
          {&A::g1, "gelu", hidden},
          {&A::gd, "gelu dropout", hidden},
          {&A::f2, "linear2", tokens},
          {&A::r2, "residual2", tokens},
          {&A::mean2, "mean2", stats},
          {&A::rstd2, "rstd2", stats},
          {&A::out, "out", tokens},
          {&A::workspace, "attention workspace", {workspace}}};
}

std::vector<Slot<EncoderLayerScratch>> scratch_slots(const EncoderLayerConfig& c, int batch,
                                                     int length) {
  const int64_t B = batch, L = length, W = c.width, F = c.ffn;
  const Shape tokens{B, L, W}, hidden{B, L, F};
  using S = EncoderLayerScratch;
  return {{&S::d_r2, "d_residual2", tokens}, {&S::d_f2, "d_linear2", tokens},
          {&S::d_gd, "d_gelu dropout", hidden}, {&S::d_g1, "d_gelu", hidden},
          {&S::d_x1, "d_norm1", tokens},     {&S::d_r1, "d_residual1", tokens},
          {&S::d_o, "d_out_proj", tokens},   {&S::d_att, "d_attention", tokens},
          {&S::d_qkv, "d_qkv", {B, L, 3 * W}}};
}

// Column block j (q, k or v) of the fused [B, L, 3W] projection, rows 3W apart.
Tensor qkv_part(const Tensor& qkv, const EncoderLayerConfig& c, int j) {
  return qkv.view(static_cast<size_t>(j) * c.width, {qkv.dim(0), qkv.dim(1), c.width},
                  qkv.name + " part " + std::to_string(j));
}

}  // namespace

void encoder_layer_declare(ParamStore& store, const std::string& prefix,
                           const EncoderLayerConfig& config) {
  check_config(config);
  slots_declare(store, prefix, param_slots(config));
}

int64_t encoder_layer_parameter_count(const EncoderLayerConfig& config) {
  int64_t n = 0;
  for (const auto& slot : param_slots(config)) n += shape_numel(slot.shape);
  return n;
}

EncoderLayerParams encoder_layer_params(const ParamStore& store, const std::string& prefix,
                                        bool grads) {
  return slots_params(store, prefix, param_slots(EncoderLayerConfig{}), grads);
}

size_t encoder_layer_acts_size(const EncoderLayerConfig& config, int batch, int length) {
  check_config(config);
  return slots_size(act_slots(config, batch, length));
}

size_t encoder_layer_scratch_size(const EncoderLayerConfig& config, int batch, int length) {
  check_config(config);
  return slots_size(scratch_slots(config, batch, length));
}

EncoderLayerActs encoder_layer_acts(Arena& arena, const EncoderLayerConfig& config, int batch,
                                    int length) {
  check_config(config);
  return slots_alloc(arena, act_slots(config, batch, length), "encoder_layer");
}

EncoderLayerScratch encoder_layer_scratch(Arena& arena, const EncoderLayerConfig& config,
                                          int batch, int length) {
  check_config(config);
  return slots_alloc(arena, scratch_slots(config, batch, length), "encoder_layer");
}

void encoder_layer_forward(Context& ctx, const EncoderLayerConfig& config,
                           const EncoderLayerActs& a, const EncoderLayerParams& p, const Tensor& x,
                           const Tensor& lengths, bool train, uint64_t seed, int first_site) {
  check_config(config);
  const int batch = static_cast<int>(a.out.dim(0)), length = static_cast<int>(a.out.dim(1));
  require_shape(x, a.out.shape, "encoder_layer_forward");
  const float p_drop = train ? config.dropout : 0.0f;
  const auto offset = [&](Site s) { return encoder_layer_dropout_offset(first_site + s); };
  ops::linear_forward(ctx, a.qkv, x, p.in_w, p.in_b);
  ops::attention_forward(ctx, attention_shape(config, batch, length), a.att, a.probs, a.workspace,
                         qkv_part(a.qkv, config, 0), qkv_part(a.qkv, config, 1),
                         qkv_part(a.qkv, config, 2), lengths, p_drop, seed, offset(kAttention));
  ops::linear_forward(ctx, a.o, a.att, p.out_w, p.out_b);
  ops::dropout_add_forward(ctx, a.r1, x, a.o, p_drop, seed, offset(kAttentionOut));
  ops::layernorm_forward(ctx, a.x1, a.mean1, a.rstd1, a.r1, p.norm1_w, p.norm1_b, config.eps);
  ops::linear_forward(ctx, a.f1, a.x1, p.fc1_w, p.fc1_b);
  ops::activation_forward(ctx, Activation::gelu, a.g1, a.f1);
  ops::dropout_forward(ctx, a.gd, a.g1, p_drop, seed, offset(kFfnHidden));
  ops::linear_forward(ctx, a.f2, a.gd, p.fc2_w, p.fc2_b);
  ops::dropout_add_forward(ctx, a.r2, a.x1, a.f2, p_drop, seed, offset(kFfnOut));
  ops::layernorm_forward(ctx, a.out, a.mean2, a.rstd2, a.r2, p.norm2_w, p.norm2_b, config.eps);
}

void encoder_layer_backward(Context& ctx, const EncoderLayerConfig& config, const Tensor& d_x,
                            const EncoderLayerParams& g, const EncoderLayerScratch& s,
                            const Tensor& d_y, const EncoderLayerActs& a,
                            const EncoderLayerParams& p, const Tensor& x, const Tensor& lengths,
                            bool train, uint64_t seed, int first_site) {
  check_config(config);
  const int batch = static_cast<int>(a.out.dim(0)), length = static_cast<int>(a.out.dim(1));
  for (const Tensor* t : {&d_x, &d_y, &x}) require_shape(*t, a.out.shape, "encoder_layer_backward");
  const float p_drop = train ? config.dropout : 0.0f;
  const auto offset = [&](Site site) { return encoder_layer_dropout_offset(first_site + site); };
  // FFN branch: out = LN2(x1 + drop(linear2(drop(gelu(linear1(x1)))))).
  ops::layernorm_backward(ctx, s.d_r2, g.norm2_w, g.norm2_b, d_y, a.r2, a.mean2, a.rstd2, p.norm2_w);
  ops::dropout_backward(ctx, s.d_f2, s.d_r2, p_drop, seed, offset(kFfnOut));
  ops::linear_backward(ctx, s.d_gd, g.fc2_w, g.fc2_b, s.d_f2, a.gd, p.fc2_w);
  ops::dropout_backward(ctx, s.d_g1, s.d_gd, p_drop, seed, offset(kFfnHidden));
  ops::activation_backward(ctx, Activation::gelu, s.d_gd, s.d_g1, a.f1);  // d_gd now holds d_f1
  ops::linear_backward(ctx, s.d_x1, g.fc1_w, g.fc1_b, s.d_gd, a.x1, p.fc1_w);
  ops::axpy(ctx, s.d_x1, s.d_r2, 1.0f);  // the skip connection around the FFN
  // Attention branch: x1 = LN1(x + drop(out_proj(attention(in_proj(x))))).
  ops::layernorm_backward(ctx, s.d_r1, g.norm1_w, g.norm1_b, s.d_x1, a.r1, a.mean1, a.rstd1,
                          p.norm1_w);
  ops::dropout_backward(ctx, s.d_o, s.d_r1, p_drop, seed, offset(kAttentionOut));
  ops::linear_backward(ctx, s.d_att, g.out_w, g.out_b, s.d_o, a.att, p.out_w);
  ops::attention_backward(ctx, attention_shape(config, batch, length), qkv_part(s.d_qkv, config, 0),
                          qkv_part(s.d_qkv, config, 1), qkv_part(s.d_qkv, config, 2), a.workspace,
                          s.d_att, qkv_part(a.qkv, config, 0), qkv_part(a.qkv, config, 1),
                          qkv_part(a.qkv, config, 2), a.probs, lengths, p_drop, seed,
                          offset(kAttention));
  ops::linear_backward(ctx, d_x, g.in_w, g.in_b, s.d_qkv, x, p.in_w);
  ops::axpy(ctx, d_x, s.d_r1, 1.0f);  // the skip connection around attention
}

}  // namespace coamd::models
