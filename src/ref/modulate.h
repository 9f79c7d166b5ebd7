#pragma once

#include "ref/ref.h"

namespace coamd::ref {

// x and the token gradients are [B*L, C] (sample-major rows); shift, scale and gate are [B, C].
Mat modulate_forward(const Mat& x, const Mat& shift, const Mat& scale);
struct ModulateBackward {
  Mat d_x, d_shift, d_scale;
};
ModulateBackward modulate_backward(const Mat& d_out, const Mat& x, const Mat& scale);

// Returns residual + gate * x.
Mat gate_residual_forward(const Mat& residual, const Mat& x, const Mat& gate);
struct GateResidualBackward {
  Mat d_x, d_gate;
};
GateResidualBackward gate_residual_backward(const Mat& d_residual, const Mat& x, const Mat& gate);

// Each row of the [B, C] conditioning repeated for the L = rows / B tokens of its sample.
Mat broadcast_tokens(const Mat& cond, int64_t rows);
// The inverse reduction: [B*L, C] summed over each sample's L tokens to [B, C].
Mat sum_tokens(const Mat& tokens, int64_t batch);

}  // namespace coamd::ref
