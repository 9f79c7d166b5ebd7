#include "ref/contrastive_loss.h"

#include <algorithm>

namespace coamd::ref {
namespace {

int mismatched_row(int i, int shift, int64_t rows) { return static_cast<int>((i + shift) % rows); }

}  // namespace

ContrastiveLoss contrastive_loss_forward(const Mat& text, const Mat& motion, int shift, double margin) {
  ContrastiveLoss loss;
  const int64_t B = text.rows();
  for (int i = 0; i < B; ++i) {
    loss.matched += (text.row(i) - motion.row(i)).squaredNorm();
    const double hinge = std::max(0.0, margin - (text.row(i) - motion.row(mismatched_row(i, shift, B))).norm());
    loss.mismatched += hinge * hinge;
  }
  loss.matched /= double(B);
  loss.mismatched /= double(B);
  return loss;
}

ContrastiveLossGrad contrastive_loss_backward(const Mat& text, const Mat& motion, int shift, double margin,
                                              double grad_scale) {
  const int64_t B = text.rows();
  const double s = grad_scale / double(B);
  ContrastiveLossGrad g{Mat::Zero(B, text.cols()), Mat::Zero(B, text.cols())};
  for (int i = 0; i < B; ++i) {
    const int j = mismatched_row(i, shift, B);
    g.d_text.row(i) += 2 * s * (text.row(i) - motion.row(i));
    g.d_motion.row(i) -= 2 * s * (text.row(i) - motion.row(i));
    const Eigen::RowVectorXd diff = text.row(i) - motion.row(j);
    const double d = diff.norm();
    if (d <= 0 || d >= margin) continue;
    // d/d diff of (margin - |diff|)^2 = -2 (margin - |diff|) diff / |diff|
    const Eigen::RowVectorXd slope = -2 * s * (margin - d) / d * diff;
    g.d_text.row(i) += slope;
    g.d_motion.row(j) -= slope;
  }
  return g;
}

}  // namespace coamd::ref
