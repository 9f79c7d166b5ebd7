// Elementwise arithmetic, one work-item per element. Each work-item reads its element's inputs
// before writing, so an output may alias an input.

__kernel void add_forward(TENSOR(out), TENSOR(a), TENSOR(b), const int n) {
  BIND(out); BIND(a); BIND(b);
  const int i = get_global_id(0);
  if (i < n) out[i] = a[i] + b[i];
}

__kernel void mul_forward(TENSOR(out), TENSOR(a), TENSOR(b), const int n) {
  BIND(out); BIND(a); BIND(b);
  const int i = get_global_id(0);
  if (i < n) out[i] = a[i] * b[i];
}

// Both gradients in one pass (a gradient that is not wanted runs as mul_forward instead).
__kernel void mul_backward(TENSOR(d_a), TENSOR(d_b), TENSOR(d_out), TENSOR(a), TENSOR(b),
                           const int n) {
  BIND(d_a); BIND(d_b); BIND(d_out); BIND(a); BIND(b);
  const int i = get_global_id(0);
  if (i >= n) return;
  const float g = d_out[i], x = a[i], y = b[i];
  d_a[i] = g * y;
  d_b[i] = g * x;
}

__kernel void scale_forward(TENSOR(out), TENSOR(in), const int n, const float alpha) {
  BIND(out); BIND(in);
  const int i = get_global_id(0);
  if (i < n) out[i] = alpha * in[i];
}

__kernel void axpy(TENSOR(y), TENSOR(x), const int n, const float alpha) {
  BIND(y); BIND(x);
  const int i = get_global_id(0);
  if (i < n) y[i] += alpha * x[i];
}
