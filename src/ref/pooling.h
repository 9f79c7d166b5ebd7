#pragma once

#include <vector>

#include "ref/ref.h"

namespace coamd::ref {

// in is [B*T, C] (sample-major rows); lengths clamped to [0, T]; out is [B, C].
Mat masked_mean_forward(const Mat& in, const std::vector<int>& lengths);
// Returns d_in [B*T, C].
Mat masked_mean_backward(const Mat& d_out, const std::vector<int>& lengths, int64_t T);

}  // namespace coamd::ref
