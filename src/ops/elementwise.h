// Elementwise arithmetic on tensors of equal numel (shapes may differ). Outputs may alias inputs.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

// out = a + b. The backward is the identity, d_a = d_b = d_out: pass d_out on, copy() it, or
// axpy(ctx, d_a, d_out, 1) where the gradient accumulates.
void add_forward(Context& ctx, const Tensor& out, const Tensor& a, const Tensor& b);

// out = a * b.
void mul_forward(Context& ctx, const Tensor& out, const Tensor& a, const Tensor& b);
// d_a = d_out * b, d_b = d_out * a (overwrite); an empty Tensor skips that gradient.
void mul_backward(Context& ctx, const Tensor& d_a, const Tensor& d_b, const Tensor& d_out,
                  const Tensor& a, const Tensor& b);

// out = alpha * in. The backward is scale_forward(d_in, d_out, alpha).
void scale_forward(Context& ctx, const Tensor& out, const Tensor& in, float alpha);

// y += alpha * x: accumulates gradients where streams join.
void axpy(Context& ctx, const Tensor& y, const Tensor& x, float alpha);

}  // namespace coamd::ops
