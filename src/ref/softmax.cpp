#include "ref/softmax.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace coamd::ref {
namespace {

void softmax_row(Mat& out, const Mat& in, int64_t r, int64_t valid) {
  out.row(r).setZero();
  if (valid == 0) return;
  const double m = in.row(r).head(valid).maxCoeff();
  if (m == -std::numeric_limits<double>::infinity()) return;
  const Vec e = (in.row(r).head(valid).array() - m).exp().transpose();
  out.row(r).head(valid) = e.transpose() / e.sum();
}

}  // namespace

Mat softmax_forward(const Mat& in) {
  Mat out(in.rows(), in.cols());
  for (int64_t r = 0; r < in.rows(); ++r) softmax_row(out, in, r, in.cols());
  return out;
}

Mat softmax_masked_forward(const Mat& in, const std::vector<int>& lengths, int rows_per_length) {
  Mat out(in.rows(), in.cols());
  for (int64_t r = 0; r < in.rows(); ++r) {
    const int64_t valid = std::clamp<int64_t>(lengths[r / rows_per_length], 0, in.cols());
    softmax_row(out, in, r, valid);
  }
  return out;
}

Mat softmax_backward(const Mat& d_out, const Mat& out) {
  const Vec dot = d_out.cwiseProduct(out).rowwise().sum();
  return out.array() * (d_out.colwise() - dot).array();
}

Mat softmax_dropout_backward(const Mat& d_kept, const Mat& out, const Mat& kept) {
  const Vec dot = d_kept.cwiseProduct(kept).rowwise().sum();
  return kept.cwiseProduct(d_kept) - Mat(out.array().colwise() * dot.array());
}

}  // namespace coamd::ref
