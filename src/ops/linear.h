// Fully connected layer y = x W^T + b with PyTorch's weight layout [out_features, in_features].
// Inputs may have any leading shape: all but the last dimension are rows.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

// out [rows, out_f] = in [rows, in_f] * weight [out_f, in_f]^T + bias [out_f] (empty: no bias).
void linear_forward(Context& ctx, const Tensor& out, const Tensor& in, const Tensor& weight,
                    const Tensor& bias);

// d_in = d_out * weight (overwrites; empty = skip), d_weight += d_out^T * in (empty = skip, for
// frozen weights), d_bias += column sums of d_out (empty = skip). d_in is written last, so it may
// alias `in` (conv1d reuses its im2col workspace this way).
void linear_backward(Context& ctx, const Tensor& d_in, const Tensor& d_weight, const Tensor& d_bias,
                     const Tensor& d_out, const Tensor& in, const Tensor& weight);

}  // namespace coamd::ops
