#pragma once

#include <cstdint>
#include <vector>

#include "ref/ref.h"

namespace coamd::ref {

// parts [rows, C_i] -> [rows, sum C_i]
Mat concat_forward(const std::vector<Mat>& parts);
// The column blocks of d_out of the given widths.
std::vector<Mat> concat_backward(const Mat& d_out, const std::vector<int64_t>& widths);

}  // namespace coamd::ref
