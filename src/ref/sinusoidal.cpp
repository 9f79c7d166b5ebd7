#include "ref/sinusoidal.h"

#include <cmath>

namespace coamd::ref {

Mat sinusoidal_positions(int64_t length, int64_t dim, int64_t start) {
  Mat pe(length, dim);
  for (int64_t p = 0; p < length; ++p)
    for (int64_t c = 0; c < dim; ++c) {
      const double angle = static_cast<double>(start + p) /
                           std::pow(10000.0, static_cast<double>(c - c % 2) / static_cast<double>(dim));
      pe(p, c) = c % 2 ? std::cos(angle) : std::sin(angle);
    }
  return pe;
}

Mat timestep_embedding(const Vec& t, int64_t dim) {
  const int64_t half = dim / 2;
  Mat out = Mat::Zero(t.size(), dim);
  for (int64_t n = 0; n < t.size(); ++n)
    for (int64_t i = 0; i < half; ++i) {
      const double angle = t[n] * std::exp(-std::log(10000.0) * static_cast<double>(i) /
                                           static_cast<double>(half));
      out(n, i) = std::cos(angle);
      out(n, half + i) = std::sin(angle);
    }
  return out;
}

}  // namespace coamd::ref
