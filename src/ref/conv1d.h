#pragma once

#include "ops/conv1d.h"
#include "ref/ref.h"

namespace coamd::ref {

// Direct (loop) convolution on flat row-major tensors: in [B, T_in, C_in], weight
// [C_out, K, C_in], bias [C_out] or size 0; returns [B, T_out, C_out].
Vec conv1d_forward(const ops::Conv1dShape& shape, const Vec& in, const Vec& weight,
                   const Vec& bias);

struct Conv1dGrads {
  Vec d_in, d_weight, d_bias;
};
Conv1dGrads conv1d_backward(const ops::Conv1dShape& shape, const Vec& d_out, const Vec& in,
                            const Vec& weight);

}  // namespace coamd::ref
