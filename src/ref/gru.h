// Double-precision reference of ops/gru.h: one direction of a GRU over [B, T, I] rows (row
// b * T + t), sample b running over its first lengths[b] frames (clamped to [0, T]), forwards or,
// with `reverse`, from frame lengths[b] - 1 down to 0 (packed-sequence semantics). Padded frames
// give zero outputs; the final state of a sample of length 0 is its initial state.
#pragma once

#include <vector>

#include "ref/ref.h"

namespace coamd::ref {

// PyTorch's layout: gate rows r, z, n; weight_ih [3H, I], weight_hh [3H, H], biases [3H] (size 0:
// none).
struct GruParams {
  Mat weight_ih, weight_hh;
  Vec bias_ih, bias_hh;
};

struct GruForward {
  Mat out;    // [B * T, H]
  Mat final;  // [B, H]
};
GruForward gru_forward(const Mat& in, const std::vector<int>& lengths, const Mat& h0,
                       const GruParams& p, bool reverse);

struct GruBackward {
  Mat d_in, d_h0;
  GruParams d_params;  // this call's contributions
};
// d_out [B * T, H] and d_final [B, H]; either may have size 0 (no gradient).
GruBackward gru_backward(const Mat& d_out, const Mat& d_final, const Mat& in,
                         const std::vector<int>& lengths, const Mat& h0, const GruParams& p,
                         bool reverse);

}  // namespace coamd::ref
