// The flow-matching head (model-spec §4, "SimpleMLPAdaLN"): a residual MLP that predicts the
// velocity of one noisy latent token x_t [D] given the time t and the transformer's output z [W]
// for that token. Rows are independent tokens, so every adaLN conditioning is per row:
//   y   = TimeMLP(timestep_embedding(t)) + Linear(W -> Wh)(z),   TimeMLP = Linear, SiLU, Linear
//   x   = Linear(D -> Wh)(x_t)
//   per block: (shift, scale, gate) = Linear(Wh -> 3Wh)(SiLU(y))
//              x += gate * fc2(SiLU(fc1(LN_affine(x) * (1 + scale) + shift)))
//   (shift, scale) = Linear(Wh -> 2Wh)(SiLU(y));  v = Linear(Wh -> D)(LN(x) * (1 + scale) + shift)
// LN eps 1e-6; the blocks' LN has affine parameters, the final one none. t is used directly (not
// scaled by 1000). llm.c layout as models/transformer_block.h.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "runtime/context.h"
#include "runtime/tensor.h"

namespace coamd::models {

struct FlowHeadConfig {
  int channels = 512;       // D: token channels (input x_t and velocity)
  int condition = 1024;     // W: the transformer's width
  int width = 1792;         // Wh
  int blocks = 16;
  int frequency_dim = 256;  // sinusoidal timestep features
  float eps = 1e-6f;
};

struct FlowHeadBlockParams {
  Tensor norm_w, norm_b, ada_w, ada_b, fc1_w, fc1_b, fc2_w, fc2_b;
};
// Weights [out, in]. From the gradient buffer, their gradients.
struct FlowHeadParams {
  Tensor in_w, in_b, time1_w, time1_b, time2_w, time2_b, cond_w, cond_b, final_ada_w,
      final_ada_b, out_w, out_b;
  std::vector<FlowHeadBlockParams> blocks;
};

// Declares "<prefix>input.weight", ..., "<prefix>block<i>.fc2.bias", ..., "<prefix>out.bias".
void flow_head_declare(ParamStore& store, const std::string& prefix, const FlowHeadConfig& config);
FlowHeadParams flow_head_params(const ParamStore& store, const std::string& prefix,
                                const FlowHeadConfig& config, bool grads);
// The spec's initialisation, deterministic in seed: Xavier-uniform Linear weights with zero
// biases, the time MLP's weights N(0, 0.02), the blocks' LN weight 1 and bias 0, every adaLN
// projection and the output Linear zero (the head starts by predicting v = 0).
void flow_head_init(Context& ctx, const ParamStore& store, const std::string& prefix,
                    const FlowHeadConfig& config, uint64_t seed);

struct FlowHeadBlockActs {
  Tensor ada, ln, mean, rstd, h, f1, a1, f2, out;
};
// Saved by the forward for the backward; v [N, D] is the velocity. The time MLP's t_freq, t1, t1s
// and t_emb hold as many rows as t; shared_bias [H] (cond_b + t_emb) only with a shared t.
struct FlowHeadActs {
  Tensor t_freq, t1, t1s, t_emb, shared_bias, y, sy, x0, final_ada, mean, rstd, hf, v;
  std::vector<FlowHeadBlockActs> blocks;
  bool forward_only = false;  // FlowHeadKeep::forward_only: the blocks share two sets of buffers
};
// What the forward keeps. for_backward: every block's activations. forward_only (sampling): block
// i writes the buffers of block i mod 2, so each block reads its input from the other set and the
// activations no longer grow with the blocks (at `paper`, 16 blocks, and 3,136 rows of a batch of
// 32, 3.2 GB against 0.4); the backward then refuses them.
enum class FlowHeadKeep { for_backward, forward_only };
struct FlowHeadScratch {
  Tensor d_x, d_tmp, d_h, d_f1, d_a1, d_ada, d_final_ada, d_hf, d_sy, d_sy_part, d_y, d_t1s, d_t1;
};

size_t flow_head_acts_size(const FlowHeadConfig& config, int64_t rows,
                           FlowHeadKeep keep = FlowHeadKeep::for_backward);
size_t flow_head_scratch_size(const FlowHeadConfig& config, int64_t rows);
FlowHeadActs flow_head_acts(Arena& arena, const FlowHeadConfig& config, int64_t rows,
                            FlowHeadKeep keep = FlowHeadKeep::for_backward);
FlowHeadScratch flow_head_scratch(Arena& arena, const FlowHeadConfig& config, int64_t rows);

// x_t [N, D], t [N] or [1], z [N, W] -> acts.v [N, D] (and what the backward reads). t [1] is one
// time shared by every row (an ODE step of sampling): the time MLP then runs once, not per row.
void flow_head_forward(Context& ctx, const FlowHeadConfig& config, const FlowHeadActs& acts,
                       const FlowHeadParams& params, const Tensor& x_t, const Tensor& t,
                       const Tensor& z);
// d_v [N, D] -> d_z [N, W] (overwritten; empty skips it) and the parameter gradients (+=). x_t is
// data: it gets no gradient. Inputs and acts as in the forward, which must have had t [N] and
// acts kept for_backward: a shared t [1] and forward_only acts are forward-only (an Error here).
void flow_head_backward(Context& ctx, const FlowHeadConfig& config, const Tensor& d_z,
                        const FlowHeadParams& grads, const FlowHeadScratch& scratch,
                        const Tensor& d_v, const FlowHeadActs& acts, const FlowHeadParams& params,
                        const Tensor& x_t, const Tensor& t, const Tensor& z);

}  // namespace coamd::models
