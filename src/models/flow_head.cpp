#include "models/flow_head.h"

#include <algorithm>
#include <cmath>

#include "models/slots.h"
#include "ops/activation.h"
#include "ops/dropout.h"
#include "ops/elementwise.h"
#include "ops/layernorm.h"
#include "ops/linear.h"
#include "ops/modulate.h"
#include "ops/sinusoidal.h"
#include "runtime/error.h"

namespace coamd::models {
namespace {

using ops::Activation;

void check_config(const FlowHeadConfig& c) {
  require(c.channels > 0 && c.condition > 0 && c.width > 0 && c.blocks > 0 && c.frequency_dim > 1,
          "flow_head: channels, condition, width and blocks must be positive and frequency_dim > 1 "
          "(got " + std::to_string(c.channels) + ", " + std::to_string(c.condition) + ", " +
              std::to_string(c.width) + ", " + std::to_string(c.blocks) + ", " +
              std::to_string(c.frequency_dim) + ")");
}

std::string block_prefix(const std::string& prefix, int i) {
  return prefix + "block" + std::to_string(i) + ".";
}

std::vector<Slot<FlowHeadParams>> head_slots(const FlowHeadConfig& c) {
  const int64_t D = c.channels, W = c.condition, H = c.width, F = c.frequency_dim;
  using P = FlowHeadParams;
  return {{&P::in_w, "input.weight", {H, D}},          {&P::in_b, "input.bias", {H}},
          {&P::time1_w, "time.fc1.weight", {H, F}},    {&P::time1_b, "time.fc1.bias", {H}},
          {&P::time2_w, "time.fc2.weight", {H, H}},    {&P::time2_b, "time.fc2.bias", {H}},
          {&P::cond_w, "cond.weight", {H, W}},         {&P::cond_b, "cond.bias", {H}},
          {&P::final_ada_w, "final.adaln.weight", {2 * H, H}},
          {&P::final_ada_b, "final.adaln.bias", {2 * H}},
          {&P::out_w, "out.weight", {D, H}},           {&P::out_b, "out.bias", {D}}};
}

std::vector<Slot<FlowHeadBlockParams>> block_slots(const FlowHeadConfig& c) {
  const int64_t H = c.width;
  using P = FlowHeadBlockParams;
  return {{&P::norm_w, "norm.weight", {H}},      {&P::norm_b, "norm.bias", {H}},
          {&P::ada_w, "adaln.weight", {3 * H, H}}, {&P::ada_b, "adaln.bias", {3 * H}},
          {&P::fc1_w, "fc1.weight", {H, H}},     {&P::fc1_b, "fc1.bias", {H}},
          {&P::fc2_w, "fc2.weight", {H, H}},     {&P::fc2_b, "fc2.bias", {H}}};
}

std::vector<Slot<FlowHeadActs>> act_slots(const FlowHeadConfig& c, int64_t N) {
  const int64_t H = c.width;
  using A = FlowHeadActs;
  return {{&A::t_freq, "t_freq", {N, c.frequency_dim}}, {&A::t1, "time.fc1", {N, H}},
          {&A::t1s, "time.silu", {N, H}},               {&A::t_emb, "t_emb", {N, H}},
          {&A::shared_bias, "t_emb + cond.bias", {H}},  {&A::y, "y", {N, H}},
          {&A::sy, "silu(y)", {N, H}},                  {&A::x0, "input", {N, H}},
          {&A::final_ada, "final.adaln", {N, 2 * H}},   {&A::mean, "final.mean", {N}},
          {&A::rstd, "final.rstd", {N}},                {&A::hf, "final.h", {N, H}},
          {&A::v, "v", {N, c.channels}}};
}

std::vector<Slot<FlowHeadBlockActs>> block_act_slots(const FlowHeadConfig& c, int64_t N) {
  const int64_t H = c.width;
  using A = FlowHeadBlockActs;
  return {{&A::ada, "adaln", {N, 3 * H}}, {&A::ln, "ln", {N, H}},   {&A::mean, "mean", {N}},
          {&A::rstd, "rstd", {N}},        {&A::h, "h", {N, H}},     {&A::f1, "fc1", {N, H}},
          {&A::a1, "silu", {N, H}},       {&A::f2, "fc2", {N, H}},  {&A::out, "out", {N, H}}};
}

std::vector<Slot<FlowHeadScratch>> scratch_slots(const FlowHeadConfig& c, int64_t N) {
  const int64_t H = c.width;
  using S = FlowHeadScratch;
  return {{&S::d_x, "d_x", {N, H}},         {&S::d_tmp, "d_tmp", {N, H}},
          {&S::d_h, "d_h", {N, H}},         {&S::d_f1, "d_fc1", {N, H}},
          {&S::d_a1, "d_silu", {N, H}},     {&S::d_ada, "d_adaln", {N, 3 * H}},
          {&S::d_final_ada, "d_final.adaln", {N, 2 * H}},
          {&S::d_hf, "d_final.h", {N, H}},  {&S::d_sy, "d_silu(y)", {N, H}},
          {&S::d_sy_part, "d_silu(y) part", {N, H}},
          {&S::d_y, "d_y", {N, H}},         {&S::d_t1s, "d_time.silu", {N, H}},
          {&S::d_t1, "d_time.fc1", {N, H}}};
}

// Chunk j of a per-row adaLN projection [N, k*H], read in place with row stride k*H.
Tensor chunk(const Tensor& ada, int64_t width, int j) {
  return ada.view(static_cast<size_t>(j) * width, {ada.dim(0), width},
                  ada.name + " chunk " + std::to_string(j));
}
// Rows as samples of one token each, the layout of per-row conditioning in ops/modulate.h.
Tensor per_row(const Tensor& t) { return t.reshaped({t.dim(0), 1, t.dim(-1)}); }

// The blocks whose activations have buffers of their own.
int kept_blocks(const FlowHeadConfig& config, FlowHeadKeep keep) {
  return keep == FlowHeadKeep::for_backward ? config.blocks : std::min(config.blocks, 2);
}

}  // namespace

void flow_head_declare(ParamStore& store, const std::string& prefix, const FlowHeadConfig& config) {
  check_config(config);
  slots_declare(store, prefix, head_slots(config));
  for (int i = 0; i < config.blocks; ++i)
    slots_declare(store, block_prefix(prefix, i), block_slots(config));
}

FlowHeadParams flow_head_params(const ParamStore& store, const std::string& prefix,
                                const FlowHeadConfig& config, bool grads) {
  check_config(config);
  FlowHeadParams p = slots_params(store, prefix, head_slots(config), grads);
  for (int i = 0; i < config.blocks; ++i)
    p.blocks.push_back(slots_params(store, block_prefix(prefix, i), block_slots(config), grads));
  return p;
}

void flow_head_init(Context& ctx, const ParamStore& store, const std::string& prefix,
                    const FlowHeadConfig& config, uint64_t seed) {
  const FlowHeadParams p = flow_head_params(store, prefix, config, false);
  // Each weight draws the stream segment at its own offset in the store, so draws never overlap.
  const auto draw_offset = [&](const Tensor& t) { return static_cast<uint64_t>(t.offset); };
  const auto xavier = [&](const Tensor& w) {
    const float bound = std::sqrt(6.0f / static_cast<float>(w.dim(0) + w.dim(1)));
    ops::uniform_noise(ctx, w, seed, draw_offset(w), -bound, bound);
  };
  const auto normal = [&](const Tensor& w) { ops::gaussian_noise(ctx, w, seed, draw_offset(w), 0.0f, 0.02f); };
  xavier(p.in_w);
  xavier(p.cond_w);
  normal(p.time1_w);
  normal(p.time2_w);
  for (const Tensor* t : {&p.in_b, &p.time1_b, &p.time2_b, &p.cond_b, &p.final_ada_w, &p.final_ada_b,
                          &p.out_w, &p.out_b})
    fill(ctx, *t, 0.0f);
  for (const FlowHeadBlockParams& b : p.blocks) {
    xavier(b.fc1_w);
    xavier(b.fc2_w);
    fill(ctx, b.norm_w, 1.0f);
    for (const Tensor* t : {&b.norm_b, &b.ada_w, &b.ada_b, &b.fc1_b, &b.fc2_b}) fill(ctx, *t, 0.0f);
  }
}

size_t flow_head_acts_size(const FlowHeadConfig& config, int64_t rows, FlowHeadKeep keep) {
  check_config(config);
  return slots_size(act_slots(config, rows)) +
         static_cast<size_t>(kept_blocks(config, keep)) * slots_size(block_act_slots(config, rows));
}

size_t flow_head_scratch_size(const FlowHeadConfig& config, int64_t rows) {
  check_config(config);
  return slots_size(scratch_slots(config, rows));
}

FlowHeadActs flow_head_acts(Arena& arena, const FlowHeadConfig& config, int64_t rows,
                            FlowHeadKeep keep) {
  check_config(config);
  FlowHeadActs a = slots_alloc(arena, act_slots(config, rows), "flow_head");
  a.forward_only = keep == FlowHeadKeep::forward_only;
  const int kept = kept_blocks(config, keep);
  for (int i = 0; i < kept; ++i)
    a.blocks.push_back(slots_alloc(arena, block_act_slots(config, rows),
                                   "flow_head block" + std::to_string(i)));
  for (int i = kept; i < config.blocks; ++i) a.blocks.push_back(a.blocks[i % 2]);
  return a;
}

FlowHeadScratch flow_head_scratch(Arena& arena, const FlowHeadConfig& config, int64_t rows) {
  check_config(config);
  return slots_alloc(arena, scratch_slots(config, rows), "flow_head");
}

void flow_head_forward(Context& ctx, const FlowHeadConfig& config, const FlowHeadActs& a,
                       const FlowHeadParams& p, const Tensor& x_t, const Tensor& t,
                       const Tensor& z) {
  check_config(config);
  const int64_t N = a.v.dim(0), H = config.width;
  require_shape(x_t, a.v.shape, "flow_head_forward");
  require(t.rank() == 1 && (t.dim(0) == N || t.dim(0) == 1),
          "flow_head_forward: t '" + t.name + "' has shape " + shape_string(t.shape) +
              ", expected [" + std::to_string(N) + "] or [1]");
  require_shape(z, {N, config.condition}, "flow_head_forward");
  require(static_cast<int>(a.blocks.size()) == config.blocks &&
              static_cast<int>(p.blocks.size()) == config.blocks,
          "flow_head_forward: activations or parameters of another number of blocks");
  // The time MLP runs on t's rows only: with one t shared by every row (an ODE step of sampling)
  // its single t_emb row joins cond's bias, so y = z cond_w^T + (cond_b + t_emb) broadcasts it.
  const int64_t time_rows = t.dim(0);
  const auto time_part = [&](const Tensor& act) { return act.slice(0, time_rows); };
  ops::timestep_embedding(ctx, time_part(a.t_freq), t);
  ops::linear_forward(ctx, time_part(a.t1), time_part(a.t_freq), p.time1_w, p.time1_b);
  ops::activation_forward(ctx, Activation::silu, time_part(a.t1s), time_part(a.t1));
  ops::linear_forward(ctx, time_part(a.t_emb), time_part(a.t1s), p.time2_w, p.time2_b);
  if (time_rows == N) {
    ops::linear_forward(ctx, a.y, z, p.cond_w, p.cond_b);
    ops::add_forward(ctx, a.y, a.y, a.t_emb);
  } else {
    ops::add_forward(ctx, a.shared_bias, a.t_emb.slice(0, 1), p.cond_b);
    ops::linear_forward(ctx, a.y, z, p.cond_w, a.shared_bias);
  }
  ops::activation_forward(ctx, Activation::silu, a.sy, a.y);
  ops::linear_forward(ctx, a.x0, x_t, p.in_w, p.in_b);
  const Tensor* x = &a.x0;
  for (int i = 0; i < config.blocks; ++i) {
    const FlowHeadBlockActs& b = a.blocks[i];
    const FlowHeadBlockParams& q = p.blocks[i];
    ops::linear_forward(ctx, b.ada, a.sy, q.ada_w, q.ada_b);
    ops::layernorm_forward(ctx, b.ln, b.mean, b.rstd, *x, q.norm_w, q.norm_b, config.eps);
    ops::modulate_forward(ctx, per_row(b.h), per_row(b.ln), chunk(b.ada, H, 0), chunk(b.ada, H, 1),
                          3 * H);
    ops::linear_forward(ctx, b.f1, b.h, q.fc1_w, q.fc1_b);
    ops::activation_forward(ctx, Activation::silu, b.a1, b.f1);
    ops::linear_forward(ctx, b.f2, b.a1, q.fc2_w, q.fc2_b);
    ops::gate_residual_forward(ctx, per_row(b.out), per_row(*x), per_row(b.f2), chunk(b.ada, H, 2),
                               3 * H);
    x = &b.out;
  }
  ops::linear_forward(ctx, a.final_ada, a.sy, p.final_ada_w, p.final_ada_b);
  ops::layernorm_forward(ctx, a.hf, a.mean, a.rstd, *x,
                         {chunk(a.final_ada, H, 0), chunk(a.final_ada, H, 1), 2 * H}, config.eps);
  ops::linear_forward(ctx, a.v, a.hf, p.out_w, p.out_b);
}

void flow_head_backward(Context& ctx, const FlowHeadConfig& config, const Tensor& d_z,
                        const FlowHeadParams& g, const FlowHeadScratch& s, const Tensor& d_v,
                        const FlowHeadActs& a, const FlowHeadParams& p, const Tensor& x_t,
                        const Tensor& t, const Tensor& z) {
  check_config(config);
  const int64_t H = config.width;
  require_shape(d_v, a.v.shape, "flow_head_backward");
  // The time MLP's activations exist per row only when the forward had t [N]; a shared t [1]
  // (sampling) is forward-only.
  require(t.rank() == 1 && t.dim(0) == a.v.dim(0),
          "flow_head_backward: t '" + t.name + "' has shape " + shape_string(t.shape) +
              ", expected [" + std::to_string(a.v.dim(0)) + "] (a t shared by all rows is forward-only)");
  require(!a.forward_only,
          "flow_head_backward: the activations were kept forward-only (sampling's): they hold the "
          "last two blocks' only");
  if (!d_z.empty()) require_shape(d_z, z.shape, "flow_head_backward");
  const auto block_input = [&](int i) -> const Tensor& { return i == 0 ? a.x0 : a.blocks[i - 1].out; };
  // Final layer; s.d_x carries the residual stream's gradient from here down.
  ops::linear_backward(ctx, s.d_hf, g.out_w, g.out_b, d_v, a.hf, p.out_w);
  ops::layernorm_backward(ctx, s.d_x,
                          {chunk(s.d_final_ada, H, 0), chunk(s.d_final_ada, H, 1), 2 * H}, s.d_hf,
                          block_input(config.blocks), a.mean, a.rstd,
                          {chunk(a.final_ada, H, 0), chunk(a.final_ada, H, 1), 2 * H});
  ops::linear_backward(ctx, s.d_sy, g.final_ada_w, g.final_ada_b, s.d_final_ada, a.sy, p.final_ada_w);
  for (int i = config.blocks - 1; i >= 0; --i) {
    const FlowHeadBlockActs& b = a.blocks[i];
    const FlowHeadBlockParams &q = p.blocks[i], &gq = g.blocks[i];
    const Tensor& in = block_input(i);
    ops::gate_residual_backward(ctx, per_row(s.d_h), chunk(s.d_ada, H, 2), per_row(s.d_x),
                                per_row(b.f2), chunk(b.ada, H, 2), 3 * H);
    ops::linear_backward(ctx, s.d_a1, gq.fc2_w, gq.fc2_b, s.d_h, b.a1, q.fc2_w);
    ops::activation_backward(ctx, Activation::silu, s.d_f1, s.d_a1, b.f1);
    ops::linear_backward(ctx, s.d_h, gq.fc1_w, gq.fc1_b, s.d_f1, b.h, q.fc1_w);
    ops::modulate_backward(ctx, per_row(s.d_tmp), chunk(s.d_ada, H, 0), chunk(s.d_ada, H, 1),
                           per_row(s.d_h), per_row(b.ln), chunk(b.ada, H, 1), 3 * H);
    ops::layernorm_backward(ctx, s.d_h, gq.norm_w, gq.norm_b, s.d_tmp, in, b.mean, b.rstd, q.norm_w);
    ops::axpy(ctx, s.d_x, s.d_h, 1.0f);  // the skip connection
    ops::linear_backward(ctx, s.d_sy_part, gq.ada_w, gq.ada_b, s.d_ada, a.sy, q.ada_w);
    ops::axpy(ctx, s.d_sy, s.d_sy_part, 1.0f);
  }
  ops::linear_backward(ctx, Tensor(), g.in_w, g.in_b, s.d_x, x_t, p.in_w);
  // y = t_emb + cond(z): both branches receive d_y.
  ops::activation_backward(ctx, Activation::silu, s.d_y, s.d_sy, a.y);
  ops::linear_backward(ctx, d_z, g.cond_w, g.cond_b, s.d_y, z, p.cond_w);
  ops::linear_backward(ctx, s.d_t1s, g.time2_w, g.time2_b, s.d_y, a.t1s, p.time2_w);
  ops::activation_backward(ctx, Activation::silu, s.d_t1, s.d_t1s, a.t1);
  ops::linear_backward(ctx, Tensor(), g.time1_w, g.time1_b, s.d_t1, a.t_freq, p.time1_w);
}

}  // namespace coamd::models
