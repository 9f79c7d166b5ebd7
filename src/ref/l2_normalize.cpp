#include "ref/l2_normalize.h"

namespace coamd::ref {

L2NormalizeForward l2_normalize_forward(const Mat& in, double eps) {
  L2NormalizeForward f;
  f.norm = in.rowwise().norm().cwiseMax(eps);
  f.out = in.array().colwise() / f.norm.array();
  return f;
}

Mat l2_normalize_backward(const Mat& d_out, const Mat& out, const Vec& norm) {
  Mat d_in(d_out.rows(), d_out.cols());
  for (int64_t r = 0; r < d_out.rows(); ++r) {
    const bool clamped = out.row(r).squaredNorm() < 0.999;  // as kernels/l2_normalize.cl
    const double dot = clamped ? 0.0 : out.row(r).dot(d_out.row(r));
    d_in.row(r) = (d_out.row(r) - dot * out.row(r)) / norm[r];
  }
  return d_in;
}

}  // namespace coamd::ref
