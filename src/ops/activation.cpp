#include "ops/activation.h"

#include <string>

#include "ops/check.h"

namespace coamd::ops {

const char* activation_name(Activation a) {
  switch (a) {
    case Activation::relu: return "relu";
    case Activation::leaky_relu: return "leaky_relu";
    case Activation::gelu: return "gelu";
    case Activation::silu: return "silu";
  }
  return "unknown";
}

namespace {

// One work-item per 16 elements (kernels/activation.cl).
Range blocks16(int n) { return Range::linear((static_cast<size_t>(n) + 15) / 16); }

}  // namespace

void activation_forward(Context& ctx, Activation a, const Tensor& out, const Tensor& in,
                        float slope) {
  require_same_numel("activation_forward", out, in);
  const int n = checked_int("activation_forward", in.numel());
  const std::string kernel = std::string(activation_name(a)) + "_forward";
  if (a == Activation::leaky_relu)
    ctx.launch("activation", kernel, blocks16(n), out, in, n, slope);
  else
    ctx.launch("activation", kernel, blocks16(n), out, in, n);
}

void activation_backward(Context& ctx, Activation a, const Tensor& d_in, const Tensor& d_out,
                         const Tensor& in, float slope) {
  require_same_numel("activation_backward", d_in, d_out);
  require_same_numel("activation_backward", d_in, in);
  const int n = checked_int("activation_backward", in.numel());
  const std::string kernel = std::string(activation_name(a)) + "_backward";
  if (a == Activation::leaky_relu)
    ctx.launch("activation", kernel, blocks16(n), d_in, d_out, in, n, slope);
  else
    ctx.launch("activation", kernel, blocks16(n), d_in, d_out, in, n);
}

}  // namespace coamd::ops
