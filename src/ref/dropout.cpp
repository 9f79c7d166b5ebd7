#include "ref/dropout.h"

#include <cmath>

#include "ops/philox.h"

namespace coamd::ref {

Vec dropout_mask(int64_t n, float p, uint64_t seed, uint64_t offset) {
  Vec mask(n);
  for (int64_t i = 0; i < n; ++i)
    mask[i] = ops::philox::uniform(ops::philox::stream_bits(seed, offset + i)) >= p ? 1.0 : 0.0;
  return mask;
}

Vec dropout_forward(const Vec& in, float p, uint64_t seed, uint64_t offset) {
  const double scale = p < 1.0f ? 1.0 / (1.0 - static_cast<double>(p)) : 0.0;
  return scale * in.cwiseProduct(dropout_mask(in.size(), p, seed, offset));
}

// The forward is linear in its input with a fixed mask: its gradient is the same map.
Vec dropout_backward(const Vec& d_out, float p, uint64_t seed, uint64_t offset) {
  return dropout_forward(d_out, p, seed, offset);
}

Vec gaussian_noise(int64_t n, uint64_t seed, uint64_t offset, double mean, double std) {
  Vec out(n);
  for (int64_t i = 0; i < n; ++i) out[i] = mean + std * ops::philox::normal(seed, offset + i);
  return out;
}

Vec uniform_noise(int64_t n, uint64_t seed, uint64_t offset, double lo, double hi) {
  Vec out(n);
  for (int64_t i = 0; i < n; ++i)
    out[i] = lo + (hi - lo) * ops::philox::uniform(ops::philox::stream_bits(seed, offset + i));
  return out;
}

}  // namespace coamd::ref
