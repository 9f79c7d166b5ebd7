#pragma once

#include "ops/activation.h"
#include "ref/ref.h"

namespace coamd::ref {

Vec activation_forward(ops::Activation a, const Vec& in, double slope = 0.2);
Vec activation_backward(ops::Activation a, const Vec& d_out, const Vec& in, double slope = 0.2);

}  // namespace coamd::ref
