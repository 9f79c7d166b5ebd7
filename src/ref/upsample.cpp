#include "ref/upsample.h"

namespace coamd::ref {

Mat upsample2x_forward(const Mat& in) {
  Mat out(2 * in.rows(), in.cols());
  for (int64_t r = 0; r < out.rows(); ++r) out.row(r) = in.row(r / 2);
  return out;
}

Mat upsample2x_backward(const Mat& d_out) {
  Mat d_in(d_out.rows() / 2, d_out.cols());
  for (int64_t r = 0; r < d_in.rows(); ++r) d_in.row(r) = d_out.row(2 * r) + d_out.row(2 * r + 1);
  return d_in;
}

}  // namespace coamd::ref
