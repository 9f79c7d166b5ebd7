#pragma once

#include "ref/ref.h"

namespace coamd::ref {

Mat sinusoidal_positions(int64_t length, int64_t dim, int64_t start = 0);
Mat timestep_embedding(const Vec& t, int64_t dim);

}  // namespace coamd::ref
