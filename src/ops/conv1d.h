// 1-D convolution, time-major: input [B, T_in, C_in], output [B, T_out, C_out], weight
// [C_out, K, C_in] (k-major, so that an im2col row is K blocks of C_in), bias [C_out] or empty;
// zero padding. Computed as im2col + one GEMM (linear), or, for stride 1 with the length kept
// and a centre tap (kernel 3, padding = dilation), as one GEMM per tap on the input in place;
// backward as GEMMs + a col2im gather (the input gradient of a centre-tap convolution by the
// transposed tap GEMMs).
// PyTorch's Conv1d weight is [C_out, C_in, K]: swap the last two axes when importing one.
#pragma once

#include <cstddef>

#include "runtime/context.h"

namespace coamd::ops {

struct Conv1dShape {
  int batch, length_in, channels_in, channels_out, kernel, stride = 1, padding = 0, dilation = 1;
  // PyTorch's floor((T_in + 2p - d (K - 1) - 1) / s) + 1, or 0 when the kernel does not fit.
  int length_out() const;
};

// Elements of workspace that forward and backward need (0 for a 1x1 convolution, which needs no
// im2col).
size_t conv1d_workspace_size(const Conv1dShape& shape);

void conv1d_forward(Context& ctx, const Conv1dShape& shape, const Tensor& out, const Tensor& in,
                    const Tensor& weight, const Tensor& bias, const Tensor& workspace);

// d_in overwritten (empty = skip), d_weight and d_bias accumulated (empty = skip).
void conv1d_backward(Context& ctx, const Conv1dShape& shape, const Tensor& d_in,
                     const Tensor& d_weight, const Tensor& d_bias, const Tensor& d_out,
                     const Tensor& in, const Tensor& weight, const Tensor& workspace);

}  // namespace coamd::ops
