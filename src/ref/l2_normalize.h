#pragma once

#include "ref/ref.h"

namespace coamd::ref {

// out = in / max(|row|, eps) per row; norm = max(|row|, eps).
struct L2NormalizeForward {
  Mat out;
  Vec norm;
};
L2NormalizeForward l2_normalize_forward(const Mat& in, double eps);
// Rows whose output has norm < 1 were clamped and pass d_out / norm straight through.
Mat l2_normalize_backward(const Mat& d_out, const Mat& out, const Vec& norm);

}  // namespace coamd::ref
