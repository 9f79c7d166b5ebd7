#pragma once

#include "ref/ref.h"

namespace coamd::ref {

// The sum of each column of `in`.
Vec column_sums(const Mat& in);
// sqrt(sum of x^2).
double l2_norm(const Vec& x);

}  // namespace coamd::ref
