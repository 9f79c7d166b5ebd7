// Pairwise cosine similarity out [N, M] = normalize(a) normalize(b)^T of a [N, D] and b [M, D]
// (InfoNCE's similarity matrix), composed of l2_normalize and one GEMM. The forward saves the
// normalised rows and their norms; the backward needs only those.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

// Writes out, a_normalized [N, D], b_normalized [M, D], a_norm [N] and b_norm [M]
// (norms = max(|row|, eps), see l2_normalize.h).
void cosine_similarity_forward(Context& ctx, const Tensor& out, const Tensor& a_normalized,
                               const Tensor& b_normalized, const Tensor& a_norm,
                               const Tensor& b_norm, const Tensor& a, const Tensor& b, float eps);
// d_a [N, D] and d_b [M, D] are overwritten.
void cosine_similarity_backward(Context& ctx, const Tensor& d_a, const Tensor& d_b,
                                const Tensor& d_out, const Tensor& a_normalized,
                                const Tensor& b_normalized, const Tensor& a_norm,
                                const Tensor& b_norm);

}  // namespace coamd::ops
