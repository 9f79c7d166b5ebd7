#include "ref/loss.h"

#include <algorithm>
#include <cmath>

namespace coamd::ref {
namespace {

double value(ops::Regression kind, double d, double beta) {
  const double a = std::abs(d);
  switch (kind) {
    case ops::Regression::l1:
      return a;
    case ops::Regression::smooth_l1:
      return a < beta ? 0.5 * d * d / beta : a - 0.5 * beta;
    case ops::Regression::mse:
      return d * d;
  }
  return 0;
}

double slope(ops::Regression kind, double d, double beta) {
  const double sign = d > 0 ? 1.0 : (d < 0 ? -1.0 : 0.0);
  switch (kind) {
    case ops::Regression::l1:
      return sign;
    case ops::Regression::smooth_l1:
      return std::abs(d) < beta ? d / beta : sign;
    case ops::Regression::mse:
      return 2 * d;
  }
  return 0;
}

Vec weights(const Vec& mask, int64_t rows) { return mask.size() > 0 ? mask : Vec(Vec::Ones(rows)); }

double normaliser(const Vec& w, int64_t cols) { return double(cols) * std::max(1.0, w.sum()); }

}  // namespace

double regression_loss_forward(ops::Regression kind, const Mat& pred, const Mat& target,
                               const Vec& mask, double beta) {
  const Vec w = weights(mask, pred.rows());
  const Mat f = (pred - target).unaryExpr([&](double d) { return value(kind, d, beta); });
  return w.dot(f.rowwise().sum()) / normaliser(w, pred.cols());
}

Mat regression_loss_backward(ops::Regression kind, const Mat& pred, const Mat& target,
                             const Vec& mask, double beta, double grad_scale) {
  const Vec w = weights(mask, pred.rows());
  Mat g = (pred - target).unaryExpr([&](double d) { return slope(kind, d, beta); });
  g = g.array().colwise() * w.array();
  return g * (grad_scale / normaliser(w, pred.cols()));
}

}  // namespace coamd::ref
