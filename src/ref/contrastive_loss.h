#pragma once

#include "ops/contrastive_loss.h"
#include "ref/ref.h"

namespace coamd::ref {

// text, motion [B, E].
struct ContrastiveLoss {
  double matched = 0, mismatched = 0;
};
ContrastiveLoss contrastive_loss_forward(const Mat& text, const Mat& motion, int shift, double margin);

struct ContrastiveLossGrad {
  Mat d_text, d_motion;
};
ContrastiveLossGrad contrastive_loss_backward(const Mat& text, const Mat& motion, int shift, double margin,
                                              double grad_scale);

}  // namespace coamd::ref
