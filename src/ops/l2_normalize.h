// Row-wise L2 normalisation over the last dimension: out = in / max(|in|, eps), rows = numel / C.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

// Saves norm [rows] = max(|in|, eps), the denominator used. out may alias in.
void l2_normalize_forward(Context& ctx, const Tensor& out, const Tensor& norm, const Tensor& in,
                          float eps);
// d_in = (d_out - out <out, d_out>) / norm, or d_out / norm for rows the forward clamped to eps
// (recognised by |out| < 1, so no eps is needed here). Overwrites; d_in may alias d_out.
void l2_normalize_backward(Context& ctx, const Tensor& d_in, const Tensor& d_out, const Tensor& out,
                           const Tensor& norm);

}  // namespace coamd::ops
