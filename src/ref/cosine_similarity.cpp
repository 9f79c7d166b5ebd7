#include "ref/cosine_similarity.h"

#include "ref/l2_normalize.h"

namespace coamd::ref {

CosineSimilarityForward cosine_similarity_forward(const Mat& a, const Mat& b, double eps) {
  const L2NormalizeForward na = l2_normalize_forward(a, eps), nb = l2_normalize_forward(b, eps);
  return {na.out * nb.out.transpose(), na.out, nb.out, na.norm, nb.norm};
}

CosineSimilarityBackward cosine_similarity_backward(const Mat& d_out, const Mat& a_normalized,
                                                    const Mat& b_normalized, const Vec& a_norm,
                                                    const Vec& b_norm) {
  return {l2_normalize_backward(d_out * b_normalized, a_normalized, a_norm),
          l2_normalize_backward(d_out.transpose() * a_normalized, b_normalized, b_norm)};
}

}  // namespace coamd::ref
