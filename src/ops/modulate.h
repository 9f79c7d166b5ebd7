// adaLN conditioning of DiT-style blocks, for x [B, L, C] and per-sample conditioning rows [B, C]
// broadcast over the L tokens. The conditioning tensors are usually slices of one [B, k*C] adaLN
// projection: `cond_stride` is the distance between their rows (0 means C, i.e. dense), so a slice
// such as adaln.view(2 * C, {B, C}, "scale") with cond_stride = k*C is read and written in place.
// Per-token conditioning (the flow head: one row per token) is x reshaped to [N, 1, C].
#pragma once

#include <cstdint>

#include "runtime/context.h"

namespace coamd::ops {

// out = x * (1 + scale) + shift.
void modulate_forward(Context& ctx, const Tensor& out, const Tensor& x, const Tensor& shift,
                      const Tensor& scale, int64_t cond_stride = 0);
// d_x = d_out * (1 + scale); d_shift = sum_l d_out; d_scale = sum_l d_out * x. All overwrite;
// d_shift and d_scale use cond_stride too.
void modulate_backward(Context& ctx, const Tensor& d_x, const Tensor& d_shift,
                       const Tensor& d_scale, const Tensor& d_out, const Tensor& x,
                       const Tensor& scale, int64_t cond_stride = 0);

// residual += gate * x (residual updated in place).
void gate_residual_forward(Context& ctx, const Tensor& residual, const Tensor& x,
                           const Tensor& gate, int64_t cond_stride = 0);
// out = residual + gate * x, sparing the copy of the residual stream (out may be residual).
void gate_residual_forward(Context& ctx, const Tensor& out, const Tensor& residual, const Tensor& x,
                           const Tensor& gate, int64_t cond_stride = 0);
// d_x = gate * d_residual; d_gate = sum_l d_residual * x (both overwrite). The residual's own
// gradient passes through unchanged, so d_residual is only read.
void gate_residual_backward(Context& ctx, const Tensor& d_x, const Tensor& d_gate,
                            const Tensor& d_residual, const Tensor& x, const Tensor& gate,
                            int64_t cond_stride = 0);

}  // namespace coamd::ops
