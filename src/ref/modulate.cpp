#include "ref/modulate.h"

namespace coamd::ref {

Mat broadcast_tokens(const Mat& cond, int64_t rows) {
  const int64_t L = rows / cond.rows();
  Mat out(rows, cond.cols());
  for (int64_t r = 0; r < rows; ++r) out.row(r) = cond.row(r / L);
  return out;
}

Mat sum_tokens(const Mat& tokens, int64_t batch) {
  const int64_t L = tokens.rows() / batch;
  Mat out = Mat::Zero(batch, tokens.cols());
  for (int64_t r = 0; r < tokens.rows(); ++r) out.row(r / L) += tokens.row(r);
  return out;
}

Mat modulate_forward(const Mat& x, const Mat& shift, const Mat& scale) {
  const Mat s = broadcast_tokens(scale, x.rows());
  return x.array() * (1.0 + s.array()) + broadcast_tokens(shift, x.rows()).array();
}

ModulateBackward modulate_backward(const Mat& d_out, const Mat& x, const Mat& scale) {
  ModulateBackward b;
  b.d_x = d_out.array() * (1.0 + broadcast_tokens(scale, x.rows()).array());
  b.d_shift = sum_tokens(d_out, scale.rows());
  b.d_scale = sum_tokens(d_out.cwiseProduct(x), scale.rows());
  return b;
}

Mat gate_residual_forward(const Mat& residual, const Mat& x, const Mat& gate) {
  return residual + Mat(x.cwiseProduct(broadcast_tokens(gate, x.rows())));
}

GateResidualBackward gate_residual_backward(const Mat& d_residual, const Mat& x, const Mat& gate) {
  GateResidualBackward b;
  b.d_x = d_residual.cwiseProduct(broadcast_tokens(gate, x.rows()));
  b.d_gate = sum_tokens(d_residual.cwiseProduct(x), gate.rows());
  return b;
}

}  // namespace coamd::ref
