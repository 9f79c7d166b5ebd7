// References of dropout and noise: the same Philox stream as the device (src/ops/philox.h), the
// arithmetic in double. The keep decision compares the exact float uniform with the float p, as
// the kernel does, so masks agree bit for bit.
#pragma once

#include <cstdint>

#include "ref/ref.h"

namespace coamd::ref {

// 1 where element i is kept (uniform(seed, offset + i) >= p), else 0.
Vec dropout_mask(int64_t n, float p, uint64_t seed, uint64_t offset);
Vec dropout_forward(const Vec& in, float p, uint64_t seed, uint64_t offset);
Vec dropout_backward(const Vec& d_out, float p, uint64_t seed, uint64_t offset);

Vec gaussian_noise(int64_t n, uint64_t seed, uint64_t offset, double mean, double std);
Vec uniform_noise(int64_t n, uint64_t seed, uint64_t offset, double lo, double hi);

}  // namespace coamd::ref
