// LayerNorm over the last dimension C of a [rows, C] tensor (rows = numel / C), with optional
// affine parameters: an empty weight means 1, an empty bias means 0 (the transformer's LN has
// neither; the MAR/flow-head LNs have both).
#pragma once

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

}  // namespace coamd::ops
