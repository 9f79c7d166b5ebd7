#pragma once

#include <vector>

#include "ops/attention.h"
#include "ref/ref.h"

namespace coamd::ref {

// q, k, v, out and the gradients are [B*L, H*Dh]; probs is [B*H*L, L] (rows ordered b, h, i).
// dropout_scale, when non-empty, is the [B*H*L, L] multiplier (0 or 1/(1-p)) applied to probs
// before they weight v. shape.qkv_stride is ignored (dense matrices).
struct AttentionForward {
  Mat out, probs;
};
AttentionForward attention_forward(const ops::AttentionShape& shape, const Mat& q, const Mat& k,
                                   const Mat& v, const std::vector<int>& lengths,
                                   const Mat& dropout_scale = Mat());

// The dropout multipliers ops::attention_forward applies for (p, seed, offset): the Philox stream
// (src/ops/philox.h) over probs in order; empty when p = 0.
Mat attention_dropout_scale(const ops::AttentionShape& shape, float p, uint64_t seed,
                            uint64_t offset);

struct AttentionBackward {
  Mat d_q, d_k, d_v;
};
AttentionBackward attention_backward(const ops::AttentionShape& shape, const Mat& d_out,
                                     const Mat& q, const Mat& k, const Mat& v, const Mat& probs,
                                     const Mat& dropout_scale = Mat());

}  // namespace coamd::ref
