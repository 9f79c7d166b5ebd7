#include "ref/layernorm.h"

#include <cmath>

namespace coamd::ref {
namespace {

Mat normalized(const Mat& in, const Vec& mean, const Vec& rstd) {
  return (in.colwise() - mean).array().colwise() * rstd.array();
}

}  // namespace

LayernormForward layernorm_forward(const Mat& in, const Vec& weight, const Vec& bias, double eps) {
  LayernormForward f;
  f.mean = in.rowwise().mean();
  const Vec var = (in.colwise() - f.mean).array().square().rowwise().mean();
  f.rstd = (var.array() + eps).rsqrt();
  f.out = normalized(in, f.mean, f.rstd);
  if (weight.size() > 0) f.out = f.out.array().rowwise() * weight.transpose().array();
  if (bias.size() > 0) f.out.rowwise() += bias.transpose();
  return f;
}

LayernormBackward layernorm_backward(const Mat& d_out, const Mat& in, const Vec& mean,
                                     const Vec& rstd, const Vec& weight) {
  LayernormBackward b;
  const Mat xhat = normalized(in, mean, rstd);
  const Mat g =
      weight.size() > 0 ? Mat(d_out.array().rowwise() * weight.transpose().array()) : d_out;
  const Vec mg = g.rowwise().mean();
  const Vec mgx = g.cwiseProduct(xhat).rowwise().mean();
  const Mat centred = (g.colwise() - mg) - Mat(xhat.array().colwise() * mgx.array());
  b.d_in = centred.array().colwise() * rstd.array();
  b.d_weight = d_out.cwiseProduct(xhat).colwise().sum().transpose();
  b.d_bias = d_out.colwise().sum().transpose();
  return b;
}

}  // namespace coamd::ref
