#pragma once

#include "ref/ref.h"

namespace coamd::ref {

// Rows are the B * T frames of [B, T, C]: frame r of the output is frame r / 2 of the input
// (batch boundaries line up, so B need not be known).
Mat upsample2x_forward(const Mat& in);
Mat upsample2x_backward(const Mat& d_out);

}  // namespace coamd::ref
