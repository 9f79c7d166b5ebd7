// LayerNorm over the last dimension. One work-item per row with float16 vectors (PoCL runs that
// fast; work-group reductions with barriers are slow there). Parameter gradients are column sums,
// one work-item per block of 16 columns looping over the rows, so they are deterministic without
// atomics.
#include "block16.clh"

#define LN_WEIGHT 1
#define LN_BIAS 2

// flags: LN_WEIGHT and/or LN_BIAS when the affine parameters are present.
__kernel void layernorm_forward(TENSOR(out), TENSOR(mean), TENSOR(rstd), TENSOR(in),
                                TENSOR(weight), TENSOR(bias), const int rows, const int C,
                                const float eps, const int flags) {
  BIND(out); BIND(mean); BIND(rstd); BIND(in); BIND(weight); BIND(bias);
  const int r = get_global_id(0);
  if (r >= rows) return;
  __global const float* x = in + (size_t)r * C;
  __global float* y = out + (size_t)r * C;
  const int vec_end = C & ~15;

  float16 acc = 0.0f;
  for (int i = 0; i < vec_end; i += 16) acc += vload16(0, x + i);
  float sum = hsum16(acc);
  for (int i = vec_end; i < C; ++i) sum += x[i];
  const float m = sum / C;

  // Two passes (mean, then squared deviations) avoid the cancellation of E[x^2] - E[x]^2.
  acc = 0.0f;
  for (int i = 0; i < vec_end; i += 16) {
    const float16 d = vload16(0, x + i) - m;
    acc += d * d;
  }
  float var = hsum16(acc);
  for (int i = vec_end; i < C; ++i) var += (x[i] - m) * (x[i] - m);
  const float s = rsqrt(var / C + eps);

  for (int i = 0; i < vec_end; i += 16) {
    float16 v = (vload16(0, x + i) - m) * s;
    if (flags & LN_WEIGHT) v *= vload16(0, weight + i);
    if (flags & LN_BIAS) v += vload16(0, bias + i);
    vstore16(v, 0, y + i);
  }
  for (int i = vec_end; i < C; ++i) {
    float v = (x[i] - m) * s;
    if (flags & LN_WEIGHT) v *= weight[i];
    if (flags & LN_BIAS) v += bias[i];
    y[i] = v;
  }
  mean[r] = m;
  rstd[r] = s;
}

// d_in = rstd * (g - mean(g) - xhat * mean(g * xhat)) with g = d_out * weight (overwrites d_in).
__kernel void layernorm_backward(TENSOR(d_in), TENSOR(d_out), TENSOR(in), TENSOR(mean),
                                 TENSOR(rstd), TENSOR(weight), const int rows, const int C,
                                 const int flags) {
  BIND(d_in); BIND(d_out); BIND(in); BIND(mean); BIND(rstd); BIND(weight);
  const int r = get_global_id(0);
  if (r >= rows) return;
  __global const float* x = in + (size_t)r * C;
  __global const float* dy = d_out + (size_t)r * C;
  __global float* dx = d_in + (size_t)r * C;
  const float m = mean[r], s = rstd[r];
  const int vec_end = C & ~15;

  float16 acc_g = 0.0f, acc_gx = 0.0f;
  for (int i = 0; i < vec_end; i += 16) {
    float16 g = vload16(0, dy + i);
    if (flags & LN_WEIGHT) g *= vload16(0, weight + i);
    acc_g += g;
    acc_gx += g * (vload16(0, x + i) - m) * s;
  }
  float sum_g = hsum16(acc_g), sum_gx = hsum16(acc_gx);
  for (int i = vec_end; i < C; ++i) {
    const float g = (flags & LN_WEIGHT) ? dy[i] * weight[i] : dy[i];
    sum_g += g;
    sum_gx += g * (x[i] - m) * s;
  }
  const float mg = sum_g / C, mgx = sum_gx / C;

  for (int i = 0; i < vec_end; i += 16) {
    float16 g = vload16(0, dy + i);
    if (flags & LN_WEIGHT) g *= vload16(0, weight + i);
    const float16 xhat = (vload16(0, x + i) - m) * s;
    vstore16(s * (g - mg - xhat * mgx), 0, dx + i);
  }
  for (int i = vec_end; i < C; ++i) {
    const float g = (flags & LN_WEIGHT) ? dy[i] * weight[i] : dy[i];
    dx[i] = s * (g - mg - (x[i] - m) * s * mgx);
  }
}

// d_weight[c] += sum_r d_out[r, c] * xhat[r, c];  d_bias[c] += sum_r d_out[r, c].
__kernel void layernorm_backward_params(TENSOR(d_weight), TENSOR(d_bias), TENSOR(d_out),
                                        TENSOR(in), TENSOR(mean), TENSOR(rstd), const int rows,
                                        const int C, const int flags) {
  BIND(d_weight); BIND(d_bias); BIND(d_out); BIND(in); BIND(mean); BIND(rstd);
  const int c = get_global_id(0) * 16;
  if (c >= C) return;
  const int w = min(16, C - c);
  float16 sw = 0.0f, sb = 0.0f;
  for (int r = 0; r < rows; ++r) {
    const size_t i = (size_t)r * C + c;
    const float16 g = load16(d_out + i, w);
    sw += g * (load16(in + i, w) - mean[r]) * rstd[r];
    sb += g;
  }
  if (flags & LN_WEIGHT) store16(load16(d_weight + c, w) + sw, d_weight + c, w);
  if (flags & LN_BIAS) store16(load16(d_bias + c, w) + sb, d_bias + c, w);
}
