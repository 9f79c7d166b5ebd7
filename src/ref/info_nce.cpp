#include "ref/info_nce.h"

#include <cmath>

namespace coamd::ref {
namespace {

// 1 where an entry takes part in the softmaxes, 0 where it is excluded.
Mat kept(const Mat& sim, const Mat& exclude) {
  Mat k = Mat::Ones(sim.rows(), sim.cols());
  if (exclude.size() > 0) k = (exclude.array() == 0).cast<double>();
  k.diagonal().setOnes();
  return k;
}

// Softmax probabilities of the kept logits along rows (of `logits` as given).
Mat row_softmax(const Mat& logits, const Mat& keep) {
  Mat p = Mat::Zero(logits.rows(), logits.cols());
  for (int64_t i = 0; i < logits.rows(); ++i) {
    double top = -INFINITY;
    for (int64_t j = 0; j < logits.cols(); ++j)
      if (keep(i, j) != 0) top = std::max(top, logits(i, j));
    for (int64_t j = 0; j < logits.cols(); ++j)
      if (keep(i, j) != 0) p(i, j) = std::exp(logits(i, j) - top);
    p.row(i) /= p.row(i).sum();
  }
  return p;
}

}  // namespace

double info_nce_forward(const Mat& sim, const Mat& exclude, double temperature) {
  const Mat logits = sim / temperature, keep = kept(sim, exclude);
  const Mat p_row = row_softmax(logits, keep);
  const Mat p_col = row_softmax(logits.transpose(), keep.transpose());
  double total = 0;
  for (int64_t i = 0; i < sim.rows(); ++i) total -= std::log(p_row(i, i)) + std::log(p_col(i, i));
  return total / (2.0 * sim.rows());
}

Mat info_nce_backward(const Mat& sim, const Mat& exclude, double temperature, double grad_scale) {
  const Mat logits = sim / temperature, keep = kept(sim, exclude);
  Mat g = row_softmax(logits, keep) + Mat(row_softmax(logits.transpose(), keep.transpose()).transpose());
  g.diagonal().array() -= 2.0;
  return g * (grad_scale / (2.0 * sim.rows() * temperature));
}

}  // namespace coamd::ref
