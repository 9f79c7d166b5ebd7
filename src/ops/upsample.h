// Nearest-neighbour upsampling by 2 along time: in [B, T, C] -> out [B, 2T, C], out[b, t] =
// in[b, t / 2].
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

void upsample2x_forward(Context& ctx, const Tensor& out, const Tensor& in);
// d_in[b, t] = d_out[b, 2t] + d_out[b, 2t + 1] (overwrites).
void upsample2x_backward(Context& ctx, const Tensor& d_in, const Tensor& d_out);

}  // namespace coamd::ops
