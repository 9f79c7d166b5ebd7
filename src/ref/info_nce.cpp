#include "ref/info_nce.h"

#include <algorithm>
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

bool valid(int32_t t, int64_t classes) { return t >= 0 && t < classes; }

double valid_rows(const std::vector<int32_t>& targets, int64_t classes) {
  double n = 0;
  for (int32_t t : targets) n += valid(t, classes) ? 1 : 0;
  return std::max(1.0, n);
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
  Mat g = row_softmax(logits, keep) +
          Mat(row_softmax(logits.transpose(), keep.transpose()).transpose());
  g.diagonal().array() -= 2.0;
  return g * (grad_scale / (2.0 * sim.rows() * temperature));
}

double cross_entropy_forward(const Mat& logits, const std::vector<int32_t>& targets) {
  const Mat p = row_softmax(logits, Mat::Ones(logits.rows(), logits.cols()));
  double total = 0;
  for (int64_t r = 0; r < logits.rows(); ++r)
    if (valid(targets[r], logits.cols())) total -= std::log(p(r, targets[r]));
  return total / valid_rows(targets, logits.cols());
}

Mat cross_entropy_backward(const Mat& logits, const std::vector<int32_t>& targets,
                           double grad_scale) {
  Mat g = row_softmax(logits, Mat::Ones(logits.rows(), logits.cols()));
  for (int64_t r = 0; r < logits.rows(); ++r) {
    if (valid(targets[r], logits.cols()))
      g(r, targets[r]) -= 1;
    else
      g.row(r).setZero();
  }
  return g * (grad_scale / valid_rows(targets, logits.cols()));
}

}  // namespace coamd::ref
