#pragma once

#include <utility>

#include "ref/ref.h"

namespace coamd::ref {

Vec add_forward(const Vec& a, const Vec& b);
Vec mul_forward(const Vec& a, const Vec& b);
// {d_a, d_b}
std::pair<Vec, Vec> mul_backward(const Vec& d_out, const Vec& a, const Vec& b);
Vec scale_forward(const Vec& in, double alpha);
// y + alpha * x
Vec axpy(const Vec& y, const Vec& x, double alpha);

}  // namespace coamd::ref
