// Cross-entropies over logits, the loss staying on the device.
//
// Symmetric InfoNCE (CLIP-style) over a similarity matrix sim [N, N]: row i = motion i, column
// j = text j, positives on the diagonal. With logits l = sim / temperature,
//   loss = 0.5 * (mean_i CE(row i -> i) + mean_j CE(column j -> j)).
// exclude [N, N] (or empty): a nonzero off-diagonal entry is a false negative, removed from both
// softmaxes; the diagonal is never excluded.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

void info_nce_forward(Context& ctx, const Tensor& loss, const Tensor& sim, const Tensor& exclude,
                      float temperature);

// d_sim = grad_scale * d loss / d sim (overwrites).
void info_nce_backward(Context& ctx, const Tensor& d_sim, const Tensor& sim, const Tensor& exclude,
                       float temperature, float grad_scale);

// Plain cross-entropy: loss = mean over valid rows of -log softmax(logits [rows, classes])[target],
// targets int32 [rows]; a target outside [0, classes) marks an ignored row (no host-side check,
// which would need a read-back). The mean divides by max(1, valid rows).
void cross_entropy_forward(Context& ctx, const Tensor& loss, const Tensor& logits,
                           const Tensor& targets);

// d_logits = grad_scale * d loss / d logits (overwrites; zero on ignored rows).
void cross_entropy_backward(Context& ctx, const Tensor& d_logits, const Tensor& logits,
                            const Tensor& targets, float grad_scale);

}  // namespace coamd::ops
