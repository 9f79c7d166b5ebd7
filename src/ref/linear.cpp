#include "ref/linear.h"

namespace coamd::ref {

Mat linear_forward(const Mat& in, const Mat& weight, const Vec& bias) {
  Mat out = in * weight.transpose();
  if (bias.size() > 0) out.rowwise() += bias.transpose();
  return out;
}

LinearGrads linear_backward(const Mat& d_out, const Mat& in, const Mat& weight) {
  return {d_out * weight, d_out.transpose() * in, d_out.colwise().sum().transpose()};
}

}  // namespace coamd::ref
