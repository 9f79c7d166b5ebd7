// Row-wise L2 normalisation y = x / max(|x|, eps), one work-item per row. `norm` saves the
// denominator actually used. A row was clamped (|x| < eps) exactly when its output has norm below
// one; the backward tells the cases apart that way, so it needs no eps.

#define L2_CLAMPED_BELOW 0.999f  // |y|^2 of an unclamped row is 1 up to rounding

__kernel void l2_normalize_forward(TENSOR(out), TENSOR(norm), TENSOR(in), const int rows,
                                   const int cols, const float eps) {
  BIND(out); BIND(norm); BIND(in);
  const int r = get_global_id(0);
  if (r >= rows) return;
  __global const float* x = in + (size_t)r * cols;
  __global float* y = out + (size_t)r * cols;
  float ss = 0.0f;
  for (int j = 0; j < cols; ++j) ss += x[j] * x[j];
  const float n = fmax(sqrt(ss), eps);
  const float inv = 1.0f / n;
  for (int j = 0; j < cols; ++j) y[j] = x[j] * inv;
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
  float yy = 0.0f, dot = 0.0f;
  for (int j = 0; j < cols; ++j) {
    yy += y[j] * y[j];
    dot += y[j] * dy[j];
  }
  if (yy < L2_CLAMPED_BELOW) dot = 0.0f;
  const float inv = 1.0f / norm[r];
  for (int j = 0; j < cols; ++j) dx[j] = (dy[j] - y[j] * dot) * inv;
}
