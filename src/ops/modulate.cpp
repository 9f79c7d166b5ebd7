#include "ops/modulate.h"

#include <initializer_list>

#include "ops/check.h"

namespace coamd::ops {
namespace {

constexpr int kBand = 16 * 16;  // channels per work-item (MOD_BAND blocks in kernels/modulate.cl)

struct Dims {
  int B, L, C, stride;
  // One work-item per (sample, band of kBand channels), see kernels/modulate.cl.
  Range range() const { return Range::linear(size_t(B) * ((C + kBand - 1) / kBand)); }
};

// x is [B, L, C]; every other token tensor must match it and every conditioning tensor must be
// [B, C] whose rows, `stride` apart, fit in its buffer.
Dims check_dims(const char* op, const Tensor& x, std::initializer_list<const Tensor*> tokens,
                std::initializer_list<const Tensor*> cond, int64_t cond_stride) {
  require(x.rank() == 3, std::string(op) + ": tensor '" + x.name + "' " + shape_string(x.shape) +
                             " must be [B, L, C]");
  checked_int(op, x.numel());
  Dims d{checked_int(op, x.dim(0)), checked_int(op, x.dim(1)), checked_int(op, x.dim(2)), 0};
  const int64_t stride = cond_stride == 0 ? d.C : cond_stride;
  for (const Tensor* t : tokens) require_shape(*t, x.shape, op);
  for (const Tensor* t : cond) {
    require_shape(*t, {d.B, d.C}, op);
    require_strided_rows(op, *t, d.B, d.C, stride);
  }
  d.stride = checked_int(op, stride);
  return d;
}

}  // namespace

void modulate_forward(Context& ctx, const Tensor& out, const Tensor& x, const Tensor& shift,
                      const Tensor& scale, int64_t cond_stride) {
  const Dims d = check_dims("modulate_forward", x, {&out}, {&shift, &scale}, cond_stride);
  ctx.launch("modulate", "modulate_forward", d.range(), out, x, shift, scale, d.B,
             d.L, d.C, d.stride);
}

void modulate_backward(Context& ctx, const Tensor& d_x, const Tensor& d_shift,
                       const Tensor& d_scale, const Tensor& d_out, const Tensor& x,
                       const Tensor& scale, int64_t cond_stride) {
  const Dims d =
      check_dims("modulate_backward", x, {&d_x, &d_out}, {&d_shift, &d_scale, &scale}, cond_stride);
  ctx.launch("modulate", "modulate_backward", d.range(), d_x, d_shift,
             d_scale, d_out, x, scale, d.B, d.L, d.C, d.stride);
}

void gate_residual_forward(Context& ctx, const Tensor& residual, const Tensor& x,
                           const Tensor& gate, int64_t cond_stride) {
  gate_residual_forward(ctx, residual, residual, x, gate, cond_stride);
}

void gate_residual_forward(Context& ctx, const Tensor& out, const Tensor& residual,
                           const Tensor& x, const Tensor& gate, int64_t cond_stride) {
  const Dims d = check_dims("gate_residual_forward", x, {&out, &residual}, {&gate}, cond_stride);
  ctx.launch("modulate", "gate_residual_forward", d.range(), out, residual, x, gate, d.B, d.L,
             d.C, d.stride);
}

void gate_residual_backward(Context& ctx, const Tensor& d_x, const Tensor& d_gate,
                            const Tensor& d_residual, const Tensor& x, const Tensor& gate,
                            int64_t cond_stride) {
  const Dims d =
      check_dims("gate_residual_backward", x, {&d_x, &d_residual}, {&d_gate, &gate}, cond_stride);
  ctx.launch("modulate", "gate_residual_backward", d.range(), d_x, d_gate,
             d_residual, x, gate, d.B, d.L, d.C, d.stride);
}

}  // namespace coamd::ops
