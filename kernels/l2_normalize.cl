// Row-wise L2 normalisation y = x / max(|x|, eps), one work-item per row with float16 vectors.
// `norm` saves the denominator actually used. A row was clamped (|x| < eps) exactly when its
// output has norm below one; the backward tells the cases apart that way, so it needs no eps.
#include "block16.clh"

#define L2_CLAMPED_BELOW 0.999f  // |y|^2 of an unclamped row is 1 up to rounding

__kernel void l2_normalize_forward(TENSOR(out), TENSOR(norm), TENSOR(in), const int rows,
                                   const int cols, const float eps) {
  BIND(out); BIND(norm); BIND(in);
  const int r = get_global_id(0);
  if (r >= rows) return;
  __global const float* x = in + (size_t)r * cols;
  __global float* y = out + (size_t)r * cols;
  float16 acc = 0.0f;
  for (int j = 0; j < cols; j += 16) {
    const float16 v = load16(x + j, min(16, cols - j));
    acc += v * v;
  }
  const float n = fmax(sqrt(hsum16(acc)), eps);
  const float inv = 1.0f / n;
  for (int j = 0; j < cols; j += 16) {
    const int w = min(16, cols - j);
    store16(load16(x + j, w) * inv, y + j, w);
  }
  norm[r] = n;
}

// Unclamped: d_in = (d_out - y <y, d_out>) / norm; clamped: d_in = d_out / norm. Overwrites;
// d_in == d_out is allowed.
__kernel void l2_normalize_backward(TENSOR(d_in), TENSOR(d_out), TENSOR(out), TENSOR(norm),
                                    const int rows, const int cols) {
  BIND(d_in); BIND(d_out); BIND(out); BIND(norm);
  const int r = get_global_id(0);
  if (r >= rows) return;
  __global const float* y = out + (size_t)r * cols;
  __global const float* dy = d_out + (size_t)r * cols;
  __global float* dx = d_in + (size_t)r * cols;
  float16 acc_yy = 0.0f, acc_dot = 0.0f;
  for (int j = 0; j < cols; j += 16) {
    const int w = min(16, cols - j);
    const float16 v = load16(y + j, w);
    acc_yy += v * v;
    acc_dot += v * load16(dy + j, w);
  }
  const float dot = hsum16(acc_yy) < L2_CLAMPED_BELOW ? 0.0f : hsum16(acc_dot);
  const float inv = 1.0f / norm[r];
  for (int j = 0; j < cols; j += 16) {
    const int w = min(16, cols - j);
    store16((load16(dy + j, w) - load16(y + j, w) * dot) * inv, dx + j, w);
  }
}
