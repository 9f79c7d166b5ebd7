#include "ref/pooling.h"

#include <algorithm>

namespace coamd::ref {

Mat masked_mean_forward(const Mat& in, const std::vector<int>& lengths) {
  const int64_t B = static_cast<int64_t>(lengths.size()), T = in.rows() / B;
  Mat out = Mat::Zero(B, in.cols());
  for (int64_t b = 0; b < B; ++b) {
    const int64_t n = std::clamp<int64_t>(lengths[b], 0, T);
    if (n > 0) out.row(b) = in.block(b * T, 0, n, in.cols()).colwise().mean();
  }
  return out;
}

Mat masked_mean_backward(const Mat& d_out, const std::vector<int>& lengths, int64_t T) {
  const int64_t B = d_out.rows();
  Mat d_in = Mat::Zero(B * T, d_out.cols());
  for (int64_t b = 0; b < B; ++b) {
    const int64_t n = std::clamp<int64_t>(lengths[b], 0, T);
    for (int64_t t = 0; t < n; ++t) d_in.row(b * T + t) = d_out.row(b) / static_cast<double>(n);
  }
  return d_in;
}

}  // namespace coamd::ref
