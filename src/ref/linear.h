#pragma once

#include "ref/ref.h"

namespace coamd::ref {

// in [rows, in_f], weight [out_f, in_f], bias [out_f] or size 0 for none.
Mat linear_forward(const Mat& in, const Mat& weight, const Vec& bias);

struct LinearGrads {
  Mat d_in, d_weight;
  Vec d_bias;
};
LinearGrads linear_backward(const Mat& d_out, const Mat& in, const Mat& weight);

}  // namespace coamd::ref
