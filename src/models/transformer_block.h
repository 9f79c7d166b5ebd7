// One DiT adaLN-Zero pre-norm transformer block (model-spec §3), composed from the ops:
//   (shift_a, scale_a, gate_a, shift_m, scale_m, gate_m) = Linear(W -> 6W)(SiLU(c))
//   x1  = x  + gate_a * Dropout(O(MHA(Q, K, V of LN(x) * (1 + scale_a) + shift_a, key padding)))
//   out = x1 + gate_m * fc2(GELU_tanh(fc1(LN(x1) * (1 + scale_m) + shift_m)))
// LN has no affine parameters (eps 1e-6); Q, K, V, O are separate Linear(W -> W) with bias; the MLP
// is W -> ffn -> W. Attention dropout (of the probabilities) and the residual dropout of the
// attention branch are optional; the MLP branch has none (as the spec's).
// llm.c layout: parameters live in a ParamStore under a name prefix, the activations the backward
// needs and the backward's scratch are views of Arenas, and both passes are explicit.
#pragma once

#include <cstdint>
#include <string>

#include "runtime/context.h"
#include "runtime/tensor.h"

namespace coamd::models {

struct TransformerBlockConfig {
  int width = 1024;
  int heads = 16;  // must divide width
  int ffn = 4096;
  float attention_dropout = 0.0f;
  float residual_dropout = 0.0f;  // of the attention branch's output, before its gate
  float eps = 1e-6f;
  int head_dim() const { return width / heads; }
};

// The block's parameters (or, from the gradient buffer, their gradients), weights [out, in].
struct TransformerBlockParams {
  Tensor ada_w, ada_b, q_w, q_b, k_w, k_b, v_w, v_b, o_w, o_b, fc1_w, fc1_b, fc2_w, fc2_b;
};

// Declares "<prefix>adaln.weight", "<prefix>adaln.bias", "<prefix>q.weight", ... in `store`.
void transformer_block_declare(ParamStore& store, const std::string& prefix,
                               const TransformerBlockConfig& config);
// Views of the declared parameters (grads = false) or of their gradients (grads = true) of an
// allocated store.
TransformerBlockParams transformer_block_params(const ParamStore& store, const std::string& prefix,
                                                bool grads);

// What the forward saves for the backward; `out` [B, L, W] is the block's output. The adaLN
// projection `ada` [B, 6W] holds the six chunks in the order of the formula above.
struct TransformerBlockActs {
  Tensor s, ada, mean1, rstd1, h1, q, k, v, att, probs, o, x1, mean2, rstd2, h2, f1, g1,
      f2, out, workspace;
};
// The backward's temporaries (not needed between passes, so one set can serve a stack of blocks).
struct TransformerBlockScratch {
  Tensor d_f2, d_g1, d_f1, d_h, d_proj, d_x1, d_o, d_att, d_q, d_k, d_v, d_ada, d_s;
};

// Arena floats that transformer_block_acts / transformer_block_scratch take for batch x length.
size_t transformer_block_acts_size(const TransformerBlockConfig& config, int batch, int length);
size_t transformer_block_scratch_size(const TransformerBlockConfig& config, int batch, int length);
TransformerBlockActs transformer_block_acts(Arena& arena, const TransformerBlockConfig& config,
                                            int batch, int length);
TransformerBlockScratch transformer_block_scratch(Arena& arena,
                                                  const TransformerBlockConfig& config, int batch,
                                                  int length);

// Philox stream of the residual dropout, derived from the block's `seed` (attention dropout draws
// from `seed` itself).
uint64_t transformer_block_residual_seed(uint64_t seed);

// x [B, L, W], c [B, W], lengths int32 [B] (keys j >= lengths[b] are masked). Writes acts (acts.out
// is the result; acts.o holds the out-projection after residual dropout).
void transformer_block_forward(Context& ctx, const TransformerBlockConfig& config,
                               const TransformerBlockActs& acts, const TransformerBlockParams& params,
                               const Tensor& x, const Tensor& c, const Tensor& lengths,
                               uint64_t seed);
// d_x [B, L, W] and d_c [B, W] are overwritten; the parameter gradients accumulate (+=). d_x may
// alias d_y (d_y is read before d_x is written), so a stack of blocks can pass one buffer down.
// x, c, lengths and seed must be the forward's, and acts unchanged since.
void transformer_block_backward(Context& ctx, const TransformerBlockConfig& config,
                                const Tensor& d_x, const Tensor& d_c,
                                const TransformerBlockParams& grads,
                                const TransformerBlockScratch& scratch, const Tensor& d_y,
                                const TransformerBlockActs& acts, const TransformerBlockParams& params,
                                const Tensor& x, const Tensor& c, const Tensor& lengths,
                                uint64_t seed);

}  // namespace coamd::models
