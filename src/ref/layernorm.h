#pragma once

#include "ref/ref.h"

namespace coamd::ref {

// Rows of `in` are normalised; an empty weight / bias (size 0) means no affine term.
struct LayernormForward {
  Mat out;
  Vec mean, rstd;
};
LayernormForward layernorm_forward(const Mat& in, const Vec& weight, const Vec& bias, double eps);

struct LayernormBackward {
  Mat d_in;
  Vec d_weight, d_bias;  // this call's contributions (the device op adds them to its buffers)
};
LayernormBackward layernorm_backward(const Mat& d_out, const Mat& in, const Vec& mean,
                                     const Vec& rstd, const Vec& weight);

}  // namespace coamd::ref
