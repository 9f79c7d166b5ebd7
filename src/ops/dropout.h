// Dropout and random noise from a counter-based Philox4x32-10 stream (src/ops/philox.h). Element i
// of a tensor draws stream element offset + i of stream `seed`: callers advance `offset` by the
// tensor size between draws (and keep offset + numel < 2^64), and a (seed, offset) pair always
// reproduces the same numbers, on any device and on the host.
#pragma once

#include <cstdint>

#include "runtime/context.h"

namespace coamd::ops {

// Keeps element i iff uniform(seed, offset + i) >= p, scaled by 1 / (1 - p); p = 0 copies, p = 1
// gives zeros. p in [0, 1]; out may be in.
void dropout_forward(Context& ctx, const Tensor& out, const Tensor& in, float p, uint64_t seed,
                     uint64_t offset);
// d_in = d_out masked and scaled like the forward with the same (p, seed, offset), which
// regenerates the mask (overwrites d_in; d_in may be d_out).
void dropout_backward(Context& ctx, const Tensor& d_in, const Tensor& d_out, float p,
                      uint64_t seed, uint64_t offset);
// out = residual + dropout_forward(in) in one pass (a residual block's dropout before the skip
// sum): bit-identical to the two-kernel form. Gradients: d_in by dropout_backward with the same
// (p, seed, offset), d_residual = d_out. out may be residual or in.
void dropout_add_forward(Context& ctx, const Tensor& out, const Tensor& residual, const Tensor& in,
                         float p, uint64_t seed, uint64_t offset);

// out = mean + std * N(0, 1) by Box-Muller: stream elements 4k, 4k+1 (and 4k+2, 4k+3) pair up.
void gaussian_noise(Context& ctx, const Tensor& out, uint64_t seed, uint64_t offset, float mean,
                    float std);
// out = lo + (hi - lo) * U[0, 1) with 24-bit resolution.
void uniform_noise(Context& ctx, const Tensor& out, uint64_t seed, uint64_t offset, float lo,
                   float hi);

}  // namespace coamd::ops
