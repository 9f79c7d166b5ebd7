#include "ops/elementwise.h"

#include "ops/check.h"

namespace coamd::ops {
namespace {

// The op's name is also its kernel's name.
void binary(Context& ctx, const char* op, const Tensor& out, const Tensor& a, const Tensor& b) {
  require_same_numel(op, out, a);
  require_same_numel(op, out, b);
  const int n = checked_int(op, out.numel());
  ctx.launch("elementwise", op, Range::linear(n), out, a, b, n);
}

void scaled(Context& ctx, const char* op, const Tensor& out, const Tensor& in, float alpha) {
  require_same_numel(op, out, in);
  const int n = checked_int(op, out.numel());
  ctx.launch("elementwise", op, Range::linear(n), out, in, n, alpha);
}

}  // namespace

void add_forward(Context& ctx, const Tensor& out, const Tensor& a, const Tensor& b) {
  binary(ctx, "add_forward", out, a, b);
}

void mul_forward(Context& ctx, const Tensor& out, const Tensor& a, const Tensor& b) {
  binary(ctx, "mul_forward", out, a, b);
}

void mul_backward(Context& ctx, const Tensor& d_a, const Tensor& d_b, const Tensor& d_out,
                  const Tensor& a, const Tensor& b) {
  require_same_numel("mul_backward", d_out, a);
  require_same_numel("mul_backward", d_out, b);
  if (!d_a.empty()) require_same_numel("mul_backward", d_a, d_out);
  if (!d_b.empty()) require_same_numel("mul_backward", d_b, d_out);
  const int n = checked_int("mul_backward", d_out.numel());
  if (!d_a.empty() && !d_b.empty())
    ctx.launch("elementwise", "mul_backward", Range::linear(n), d_a, d_b, d_out, a, b, n);
  else if (!d_a.empty())
    ctx.launch("elementwise", "mul_forward", Range::linear(n), d_a, d_out, b, n);
  else if (!d_b.empty())
    ctx.launch("elementwise", "mul_forward", Range::linear(n), d_b, d_out, a, n);
}

void scale_forward(Context& ctx, const Tensor& out, const Tensor& in, float alpha) {
  scaled(ctx, "scale_forward", out, in, alpha);
}

void axpy(Context& ctx, const Tensor& y, const Tensor& x, float alpha) {
  scaled(ctx, "axpy", y, x, alpha);
}

}  // namespace coamd::ops
