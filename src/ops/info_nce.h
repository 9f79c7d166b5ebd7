// Symmetric InfoNCE (CLIP-style contrastive cross-entropy) over a similarity matrix
// sim [N, N]: row i = motion i, column j = text j, positives on the diagonal. With logits
// l = sim / temperature, loss = 0.5 * (mean_i CE(row i -> i) + mean_j CE(column j -> j)).
// exclude [N, N] (or empty): a nonzero off-diagonal entry is a false negative, removed from both
// softmaxes; the diagonal is never excluded. The loss stays on the device.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

void info_nce_forward(Context& ctx, const Tensor& loss, const Tensor& sim, const Tensor& exclude,
                      float temperature);

// d_sim = grad_scale * d loss / d sim (overwrites).
void info_nce_backward(Context& ctx, const Tensor& d_sim, const Tensor& sim, const Tensor& exclude,
                       float temperature, float grad_scale);

}  // namespace coamd::ops
