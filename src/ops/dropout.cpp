#include "ops/dropout.h"

#include <string>

#include "ops/check.h"
#include "ops/elementwise.h"

namespace coamd::ops {
namespace {

// Work-items covering stream elements offset .. offset + n - 1, one per sixteen Philox blocks
// (kernels/philox.clh).
Range stream_range(uint64_t offset, int n) {
  const uint64_t blocks = n == 0 ? 0 : (offset + n - 1) / 4 - offset / 4 + 1;
  return Range::linear(static_cast<size_t>((blocks + 15) / 16));
}

float checked_p(const char* op, float p) {
  require(p >= 0.0f && p <= 1.0f,
          std::string(op) + ": probability p = " + std::to_string(p) + " is outside [0, 1]");
  return p < 1.0f ? static_cast<float>(1.0 / (1.0 - static_cast<double>(p))) : 0.0f;
}

void masked_scale(Context& ctx, const char* op, const Tensor& out, const Tensor& in, float p,
                  uint64_t seed, uint64_t offset) {
  require_same_numel(op, out, in);
  const float scale = checked_p(op, p);
  const int n = checked_int(op, in.numel());
  if (p == 0.0f) {
    // Every element is kept at scale 1; an in-place call has nothing to do.
    if (out.buffer() != in.buffer() || out.offset != in.offset) copy(ctx, out, in);
    return;
  }
  ctx.launch("dropout", "dropout_forward", stream_range(offset, n), out, in, n, p, scale, seed,
             offset);
}

}  // namespace

void dropout_forward(Context& ctx, const Tensor& out, const Tensor& in, float p, uint64_t seed,
                     uint64_t offset) {
  masked_scale(ctx, "dropout_forward", out, in, p, seed, offset);
}

void dropout_backward(Context& ctx, const Tensor& d_in, const Tensor& d_out, float p,
                      uint64_t seed, uint64_t offset) {
  masked_scale(ctx, "dropout_backward", d_in, d_out, p, seed, offset);
}

void dropout_add_forward(Context& ctx, const Tensor& out, const Tensor& residual, const Tensor& in,
                         float p, uint64_t seed, uint64_t offset) {
  const char* op = "dropout_add_forward";
  require_same_numel(op, out, in);
  require_same_numel(op, out, residual);
  const float scale = checked_p(op, p);
  const int n = checked_int(op, in.numel());
  if (p == 0.0f) {
    add_forward(ctx, out, residual, in);
    return;
  }
  ctx.launch("dropout", "dropout_add_forward", stream_range(offset, n), out, residual, in, n, p,
             scale, seed, offset);
}

void gaussian_noise(Context& ctx, const Tensor& out, uint64_t seed, uint64_t offset, float mean,
                    float std) {
  const int n = checked_int("gaussian_noise", out.numel());
  ctx.launch("dropout", "gaussian_noise", stream_range(offset, n), out, n, mean, std,
             seed, offset);
}

void uniform_noise(Context& ctx, const Tensor& out, uint64_t seed, uint64_t offset, float lo,
                   float hi) {
  const int n = checked_int("uniform_noise", out.numel());
  ctx.launch("dropout", "uniform_noise", stream_range(offset, n), out, n, lo, hi,
             seed, offset);
}

}  // namespace coamd::ops
