// One direction of a GRU layer (PyTorch's equations and layout; the T2M evaluator's BiGRUs are two
// calls, one with `reverse`) over a padded batch [B, T, I] with per-sample lengths, as a packed
// sequence: sample b runs over frames 0 .. L_b - 1 (L_b = lengths[b] clamped to [0, T]) forwards,
// or from L_b - 1 down to 0 with `reverse`, so the backward direction starts at each sample's last
// valid frame. Padded frames give zero outputs; a sample of length 0 keeps its initial state.
//   r = sigmoid(W_ir x + b_ir + W_hr h + b_hr)     z = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
//   n = tanh(W_in x + b_in + r * (W_hn h + b_hn))  h' = (1 - z) * n + z * h
// The input projections of all frames are one GEMM (ops/linear.h); each step is a GEMM of the
// [B, H] state with W_hh and a kernel for the gates, and the backward gathers the recurrent weight
// gradients of all steps into one GEMM at the end.
#pragma once

#include <cstddef>

#include "runtime/context.h"

namespace coamd::ops {

struct GruShape {
  int batch = 0, length = 0, input = 0, hidden = 0;
  bool reverse = false;
};

// weight_ih [3H, I], weight_hh [3H, H], bias_ih [3H], bias_hh [3H] (gate rows r, z, n); a bias
// may be empty (none). As gradients: each non-empty one accumulates (+=); empty ones are skipped.
struct GruParams {
  Tensor weight_ih, weight_hh, bias_ih, bias_hh;
};

// Floats of scratch memory both passes need (the backward the most; the forward uses a prefix):
// 7 * B*T*H + B*H.
size_t gru_workspace_size(const GruShape& shape);

// out [B, T, H] (every frame's state, zero on padded frames), final [B, H] (the state after each
// sample's last step), gates [B, T, 4H] (r, z, n and W_hn h + b_hn of every frame, for the
// backward); in [B, T, I], lengths int32 [B], h0 [B, H].
void gru_forward(Context& ctx, const GruShape& shape, const Tensor& out, const Tensor& final,
                 const Tensor& gates, const Tensor& workspace, const Tensor& in,
                 const Tensor& lengths, const Tensor& h0, const GruParams& params);

// d_in [B, T, I] and d_h0 [B, H] are overwritten (either may be empty to skip it); d_params
// accumulate. d_out [B, T, H] and d_final [B, H] may be empty (no gradient through them); d_out's
// padded frames are ignored. out and gates are the forward's.
void gru_backward(Context& ctx, const GruShape& shape, const Tensor& d_in, const Tensor& d_h0,
                  const GruParams& d_params, const Tensor& workspace, const Tensor& d_out,
                  const Tensor& d_final, const Tensor& in, const Tensor& lengths, const Tensor& h0,
                  const Tensor& out, const Tensor& gates, const GruParams& params);

}  // namespace coamd::ops
