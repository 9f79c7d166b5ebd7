#pragma once

#include <cstdint>
#include <vector>

#include "ref/ref.h"

namespace coamd::ref {

// sim [N, N]; exclude [N, N] or size 0 (nonzero off-diagonal = removed from both softmaxes).
double info_nce_forward(const Mat& sim, const Mat& exclude, double temperature);
Mat info_nce_backward(const Mat& sim, const Mat& exclude, double temperature, double grad_scale);

// logits [rows, classes]; a target outside [0, classes) ignores its row.
double cross_entropy_forward(const Mat& logits, const std::vector<int32_t>& targets);
Mat cross_entropy_backward(const Mat& logits, const std::vector<int32_t>& targets,
                           double grad_scale);

}  // namespace coamd::ref
