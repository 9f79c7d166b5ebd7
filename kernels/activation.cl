// Elementwise activations. Backward kernels overwrite d_in (activation gradients never accumulate).

__kernel void relu_forward(TENSOR(out), TENSOR(in), const int n) {
  BIND(out); BIND(in);
  const int i = get_global_id(0);
  if (i < n) out[i] = fmax(in[i], 0.0f);
}

__kernel void relu_backward(TENSOR(d_in), TENSOR(d_out), TENSOR(in), const int n) {
  BIND(d_in); BIND(d_out); BIND(in);
  const int i = get_global_id(0);
  if (i < n) d_in[i] = in[i] > 0.0f ? d_out[i] : 0.0f;
}

__kernel void leaky_relu_forward(TENSOR(out), TENSOR(in), const int n, const float slope) {
  BIND(out); BIND(in);
  const int i = get_global_id(0);
  if (i < n) out[i] = in[i] > 0.0f ? in[i] : slope * in[i];
}

__kernel void leaky_relu_backward(TENSOR(d_in), TENSOR(d_out), TENSOR(in), const int n,
                                  const float slope) {
  BIND(d_in); BIND(d_out); BIND(in);
  const int i = get_global_id(0);
  if (i < n) d_in[i] = in[i] > 0.0f ? d_out[i] : slope * d_out[i];
}

// GELU, tanh form: 0.5 x (1 + tanh(u)), u = sqrt(2/pi) (x + 0.044715 x^3), evaluated as
// x * sigmoid(2u) (the same function): 1 + tanh(u) cancels for negative x in float, the sigmoid
// keeps full relative precision.
#define GELU_C 0.7978845608028654f
inline float gelu_sigmoid(float x) {
  return 1.0f / (1.0f + exp(-2.0f * GELU_C * (x + 0.044715f * x * x * x)));
}

__kernel void gelu_forward(TENSOR(out), TENSOR(in), const int n) {
  BIND(out); BIND(in);
  const int i = get_global_id(0);
  if (i >= n) return;
  out[i] = in[i] * gelu_sigmoid(in[i]);
}

// d/dx x s(2u) = s + 2 x s (1 - s) u'.
__kernel void gelu_backward(TENSOR(d_in), TENSOR(d_out), TENSOR(in), const int n) {
  BIND(d_in); BIND(d_out); BIND(in);
  const int i = get_global_id(0);
  if (i >= n) return;
  const float x = in[i], s = gelu_sigmoid(x);
  const float du = GELU_C * (1.0f + 3.0f * 0.044715f * x * x);
  d_in[i] = d_out[i] * (s + 2.0f * x * s * (1.0f - s) * du);
}

__kernel void silu_forward(TENSOR(out), TENSOR(in), const int n) {
  BIND(out); BIND(in);
  const int i = get_global_id(0);
  if (i >= n) return;
  const float x = in[i];
  out[i] = x / (1.0f + exp(-x));
}

__kernel void silu_backward(TENSOR(d_in), TENSOR(d_out), TENSOR(in), const int n) {
  BIND(d_in); BIND(d_out); BIND(in);
  const int i = get_global_id(0);
  if (i >= n) return;
  const float x = in[i];
  const float s = 1.0f / (1.0f + exp(-x));
  d_in[i] = d_out[i] * s * (1.0f + x * (1.0f - s));
}
