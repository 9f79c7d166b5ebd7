// The margin contrastive loss of T2M's text-motion evaluator (Guo et al. 2022, its matching
// stage; the loss of the evaluation suite's evaluator, issue 12): Euclidean distances between
// paired embeddings, text row i matched with motion row i and mismatched with motion row
// (i + shift) mod B, the rows shifted by one draw per batch:
//   matched    = mean_i ||t_i - m_i||^2
//   mismatched = mean_i max(0, margin - ||t_i - m_{(i + shift) mod B}||)^2
// The loss is their sum. At distance 0 the hinge's direction is undefined: its gradient is taken
// as 0 there. Both terms stay on the device.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

// matched, mismatched: 1 element each; text, motion: [B, E] with B >= 2; shift in [1, B).
void contrastive_loss_forward(Context& ctx, const Tensor& matched, const Tensor& mismatched,
                              const Tensor& text, const Tensor& motion, int shift, float margin);

// d_text, d_motion = grad_scale * d (matched + mismatched) / d text, d motion (overwrite).
void contrastive_loss_backward(Context& ctx, const Tensor& d_text, const Tensor& d_motion,
                               const Tensor& text, const Tensor& motion, int shift, float margin,
                               float grad_scale);

}  // namespace coamd::ops
