#pragma once

#include "ref/ref.h"

namespace coamd::ref {

// sim [N, N]; exclude [N, N] or size 0 (nonzero off-diagonal = removed from both softmaxes).
double info_nce_forward(const Mat& sim, const Mat& exclude, double temperature);
Mat info_nce_backward(const Mat& sim, const Mat& exclude, double temperature, double grad_scale);

}  // namespace coamd::ref
