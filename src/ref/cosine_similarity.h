#pragma once

#include "ref/ref.h"

namespace coamd::ref {

// out [N, M] = normalize(a) normalize(b)^T, with what the device op saves.
struct CosineSimilarityForward {
  Mat out, a_normalized, b_normalized;
  Vec a_norm, b_norm;
};
CosineSimilarityForward cosine_similarity_forward(const Mat& a, const Mat& b, double eps);

struct CosineSimilarityBackward {
  Mat d_a, d_b;
};
CosineSimilarityBackward cosine_similarity_backward(const Mat& d_out, const Mat& a_normalized,
                                                    const Mat& b_normalized, const Vec& a_norm,
                                                    const Vec& b_norm);

}  // namespace coamd::ref
