#pragma once

#include "ops/loss.h"
#include "ref/ref.h"

namespace coamd::ref {

// pred, target [rows, C]; mask [rows] or size 0 (all rows valid).
double regression_loss_forward(ops::Regression kind, const Mat& pred, const Mat& target,
                               const Vec& mask, double beta);
Mat regression_loss_backward(ops::Regression kind, const Mat& pred, const Mat& target,
                             const Vec& mask, double beta, double grad_scale);

}  // namespace coamd::ref
