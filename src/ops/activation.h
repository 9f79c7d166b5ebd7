// Elementwise activations: ReLU, LeakyReLU, GELU (tanh form), SiLU.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

enum class Activation { relu, leaky_relu, gelu, silu };

const char* activation_name(Activation a);  // "relu", "leaky_relu", "gelu", "silu"

// out = f(in); `slope` is LeakyReLU's negative slope and ignored by the others.
void activation_forward(Context& ctx, Activation a, const Tensor& out, const Tensor& in,
                        float slope = 0.2f);
// d_in = f'(in) * d_out (overwrites d_in).
void activation_backward(Context& ctx, Activation a, const Tensor& d_in, const Tensor& d_out,
                         const Tensor& in, float slope = 0.2f);

}  // namespace coamd::ops
