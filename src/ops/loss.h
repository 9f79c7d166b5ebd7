// Regression losses with a row mask (1 = valid row, 0 = padding):
//   loss = sum_r mask_r * sum_c f(pred - target) / (C * max(1, sum_r mask_r)),
// i.e. the mean over valid elements. f is |d| (L1), PyTorch's SmoothL1 with beta
// (0.5 d^2 / beta if |d| < beta, else |d| - 0.5 beta) or d^2 (MSE). The loss stays on the
// device: nothing here reads back to the host.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

enum class Regression { l1, smooth_l1, mse };

const char* regression_name(Regression r);  // "l1", "smooth_l1", "mse"

// loss: 1 element; pred, target: [rows, C] (any leading shape, C = last dimension);
// mask: float [rows] or empty (all rows valid).
void regression_loss_forward(Context& ctx, Regression kind, const Tensor& loss, const Tensor& pred,
                             const Tensor& target, const Tensor& mask, float beta = 1.0f);

// d_pred = grad_scale * d loss / d pred (overwrites; zero on padded rows).
void regression_loss_backward(Context& ctx, Regression kind, const Tensor& d_pred,
                              const Tensor& pred, const Tensor& target, const Tensor& mask,
                              float beta, float grad_scale);

}  // namespace coamd::ops
