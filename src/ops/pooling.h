// Masked mean pooling over time of [B, T, C] by per-sample lengths (int32 [B], clamped to [0, T]);
// a sample of length 0 pools to zeros.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

// out [B, C] = mean over t < lengths[b] of in [b, t, :].
void masked_mean_forward(Context& ctx, const Tensor& out, const Tensor& in, const Tensor& lengths);
// d_in [B, T, C] = d_out / lengths[b] on frames t < lengths[b], zero on padded frames (overwrites).
void masked_mean_backward(Context& ctx, const Tensor& d_in, const Tensor& d_out,
                          const Tensor& lengths);

}  // namespace coamd::ops
