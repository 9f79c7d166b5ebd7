// LayerNorm over the last dimension C of a [rows, C] tensor (rows = numel / C), with optional
// affine parameters: an empty weight means 1, an empty bias means 0 (the MAR/flow-head LNs have
// both), or with the adaLN modulation of DiT blocks in their place (the transformer's LN has no
// affine terms): one kernel writes the modulated result, so the normalised activations never go
// through memory.
#pragma once

#include <cstdint>

#include "runtime/context.h"

namespace coamd::ops {

// out = (in - mean) * rstd * weight + bias; saves mean [rows] and rstd [rows] = 1/sqrt(var + eps)
// (biased variance) for the backward.
void layernorm_forward(Context& ctx, const Tensor& out, const Tensor& mean, const Tensor& rstd,
                       const Tensor& in, const Tensor& weight, const Tensor& bias, float eps);

// d_in is overwritten; d_weight and d_bias accumulate (+=) and may be empty to skip them (they
// must be empty when the forward had no weight / no bias).
void layernorm_backward(Context& ctx, const Tensor& d_in, const Tensor& d_weight,
                        const Tensor& d_bias, const Tensor& d_out, const Tensor& in,
                        const Tensor& mean, const Tensor& rstd, const Tensor& weight);

// Per-sample conditioning [B, C] as in ops/modulate.h: rows `cond_stride` apart (0 means C), so
// chunks of one [B, k*C] adaLN projection are read and written in place. Row b serves the
// rows / B consecutive input rows (the L tokens) of sample b.
struct Modulation {
  Tensor shift, scale;
  int64_t cond_stride = 0;
};

// out = (in - mean) * rstd * (1 + scale) + shift; saves mean and rstd as above.
void layernorm_forward(Context& ctx, const Tensor& out, const Tensor& mean, const Tensor& rstd,
                       const Tensor& in, const Modulation& mod, float eps);

// d_in is overwritten, and so are d_mod.shift = sum_l d_out and d_mod.scale = sum_l d_out * LN(in)
// (per sample; either may be empty to skip it). mod.scale is the forward's (mod.shift is unused).
// A non-empty d_skip (the gradient of a residual path around the LN, e.g. the block's skip
// connection) is added to d_in in the same pass; it may be d_in itself.
void layernorm_backward(Context& ctx, const Tensor& d_in, const Modulation& d_mod,
                        const Tensor& d_out, const Tensor& in, const Tensor& mean,
                        const Tensor& rstd, const Modulation& mod, const Tensor& d_skip = Tensor());

}  // namespace coamd::ops
