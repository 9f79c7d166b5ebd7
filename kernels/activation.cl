// Elementwise activations, one work-item per 16 elements (float16: PoCL's cross-work-item
// vectoriser gave 256-bit code at best, explicit float16 is AVX-512). Backward kernels overwrite
// d_in (activation gradients never accumulate).
#include "block16.clh"

__kernel void relu_forward(TENSOR(out), TENSOR(in), const int n) {
  BIND(out); BIND(in);
  int c, w;
  if (!block16_of(n, &c, &w)) return;
  store16(fmax(load16(in + c, w), 0.0f), out + c, w);
}

__kernel void relu_backward(TENSOR(d_in), TENSOR(d_out), TENSOR(in), const int n) {
  BIND(d_in); BIND(d_out); BIND(in);
  int c, w;
  if (!block16_of(n, &c, &w)) return;
  store16(select((float16)(0.0f), load16(d_out + c, w), load16(in + c, w) > 0.0f), d_in + c, w);
}

__kernel void leaky_relu_forward(TENSOR(out), TENSOR(in), const int n, const float slope) {
  BIND(out); BIND(in);
  int c, w;
  if (!block16_of(n, &c, &w)) return;
  const float16 x = load16(in + c, w);
  store16(select(slope * x, x, x > 0.0f), out + c, w);
}

__kernel void leaky_relu_backward(TENSOR(d_in), TENSOR(d_out), TENSOR(in), const int n,
                                  const float slope) {
  BIND(d_in); BIND(d_out); BIND(in);
  int c, w;
  if (!block16_of(n, &c, &w)) return;
  const float16 g = load16(d_out + c, w);
  store16(select(slope * g, g, load16(in + c, w) > 0.0f), d_in + c, w);
}

// GELU, tanh form: 0.5 x (1 + tanh(u)), u = sqrt(2/pi) (x + 0.044715 x^3), evaluated as
// x * sigmoid(2u) (the same function): 1 + tanh(u) cancels for negative x in float, the sigmoid
// keeps full relative precision.
#define GELU_C 0.7978845608028654f
inline float16 gelu_sigmoid(float16 x) {
  return 1.0f / (1.0f + exp(-2.0f * GELU_C * (x + 0.044715f * x * x * x)));
}

__kernel void gelu_forward(TENSOR(out), TENSOR(in), const int n) {
  BIND(out); BIND(in);
  int c, w;
  if (!block16_of(n, &c, &w)) return;
  const float16 x = load16(in + c, w);
  store16(x * gelu_sigmoid(x), out + c, w);
}

// d/dx x s(2u) = s + 2 x s (1 - s) u'.
__kernel void gelu_backward(TENSOR(d_in), TENSOR(d_out), TENSOR(in), const int n) {
  BIND(d_in); BIND(d_out); BIND(in);
  int c, w;
  if (!block16_of(n, &c, &w)) return;
  const float16 x = load16(in + c, w), s = gelu_sigmoid(x);
  const float16 du = GELU_C * (1.0f + 3.0f * 0.044715f * x * x);
  store16(load16(d_out + c, w) * (s + 2.0f * x * s * (1.0f - s) * du), d_in + c, w);
}

__kernel void silu_forward(TENSOR(out), TENSOR(in), const int n) {
  BIND(out); BIND(in);
  int c, w;
  if (!block16_of(n, &c, &w)) return;
  const float16 x = load16(in + c, w);
  store16(x / (1.0f + exp(-x)), out + c, w);
}

__kernel void silu_backward(TENSOR(d_in), TENSOR(d_out), TENSOR(in), const int n) {
  BIND(d_in); BIND(d_out); BIND(in);
  int c, w;
  if (!block16_of(n, &c, &w)) return;
  const float16 x = load16(in + c, w);
  const float16 s = 1.0f / (1.0f + exp(-x));
  store16(load16(d_out + c, w) * s * (1.0f + x * (1.0f - s)), d_in + c, w);
}
