// LayerNorm over the last dimension, with optional affine terms or, in their place, the adaLN
// modulation of DiT blocks (out = LN(x) * (1 + scale) + shift), so the normalised activations are
// neither written nor read back. One work-item per row with float16 vectors (PoCL runs that fast;
// work-group reductions with barriers are slow there). Parameter gradients are column sums, one
// work-item per (group, block of 16 columns) looping over the group's rows, so they are
// deterministic without atomics.
//
// The affine terms are rows of [G, C] tensors `stride` apart, row r of the input using row
// r / group_rows: G = 1 (stride 0) for LN's own weight and bias; G = B samples of group_rows = L
// tokens for the modulation (weight = scale with LN_ONE_PLUS, bias = shift).
#include "block16.clh"

#define LN_WEIGHT 1
#define LN_BIAS 2
#define LN_ONE_PLUS 4    // the factor is 1 + weight (modulation scale)
#define LN_ACCUMULATE 8  // parameter gradients add to the buffers instead of overwriting them
#define LN_SKIP 16       // d_in also receives the residual path's gradient d_skip

__kernel void layernorm_forward(TENSOR(out), TENSOR(mean), TENSOR(rstd), TENSOR(in),
                                TENSOR(weight), TENSOR(bias), const int rows, const int C,
                                const int group_rows, const int stride, const float eps,
                                const int flags) {
  BIND(out); BIND(mean); BIND(rstd); BIND(in); BIND(weight); BIND(bias);
  const int r = get_global_id(0);
  if (r >= rows) return;
  __global const float* x = in + (size_t)r * C;
  __global float* y = out + (size_t)r * C;
  const size_t p = (size_t)(r / group_rows) * stride;
  __global const float* w = weight + p;
  __global const float* b = bias + p;
  const float one = (flags & LN_ONE_PLUS) ? 1.0f : 0.0f;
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
    if (flags & LN_WEIGHT) v *= one + vload16(0, w + i);
    if (flags & LN_BIAS) v += vload16(0, b + i);
    vstore16(v, 0, y + i);
  }
  for (int i = vec_end; i < C; ++i) {
    float v = (x[i] - m) * s;
    if (flags & LN_WEIGHT) v *= one + w[i];
    if (flags & LN_BIAS) v += b[i];
    y[i] = v;
  }
  mean[r] = m;
  rstd[r] = s;
}

// d_in = rstd * (g - mean(g) - xhat * mean(g * xhat)) [+ d_skip] with g = d_out * factor
// (overwrites d_in; d_skip may be d_in itself: each element is read before it is written).
__kernel void layernorm_backward(TENSOR(d_in), TENSOR(d_skip), TENSOR(d_out), TENSOR(in),
                                 TENSOR(mean), TENSOR(rstd), TENSOR(weight), const int rows,
                                 const int C, const int group_rows, const int stride,
                                 const int flags) {
  BIND(d_in); BIND(d_skip); BIND(d_out); BIND(in); BIND(mean); BIND(rstd); BIND(weight);
  const int r = get_global_id(0);
  if (r >= rows) return;
  __global const float* x = in + (size_t)r * C;
  __global const float* dy = d_out + (size_t)r * C;
  __global float* dx = d_in + (size_t)r * C;
  __global const float* skip = d_skip + (size_t)r * C;
  __global const float* w = weight + (size_t)(r / group_rows) * stride;
  const float one = (flags & LN_ONE_PLUS) ? 1.0f : 0.0f;
  const float m = mean[r], s = rstd[r];
  const int vec_end = C & ~15;

  float16 acc_g = 0.0f, acc_gx = 0.0f;
  for (int i = 0; i < vec_end; i += 16) {
    float16 g = vload16(0, dy + i);
    if (flags & LN_WEIGHT) g *= one + vload16(0, w + i);
    acc_g += g;
    acc_gx += g * (vload16(0, x + i) - m) * s;
  }
  float sum_g = hsum16(acc_g), sum_gx = hsum16(acc_gx);
  for (int i = vec_end; i < C; ++i) {
    const float g = (flags & LN_WEIGHT) ? dy[i] * (one + w[i]) : dy[i];
    sum_g += g;
    sum_gx += g * (x[i] - m) * s;
  }
  const float mg = sum_g / C, mgx = sum_gx / C;

  for (int i = 0; i < vec_end; i += 16) {
    float16 g = vload16(0, dy + i);
    if (flags & LN_WEIGHT) g *= one + vload16(0, w + i);
    const float16 xhat = (vload16(0, x + i) - m) * s;
    float16 d = s * (g - mg - xhat * mgx);
    if (flags & LN_SKIP) d += vload16(0, skip + i);
    vstore16(d, 0, dx + i);
  }
  for (int i = vec_end; i < C; ++i) {
    const float g = (flags & LN_WEIGHT) ? dy[i] * (one + w[i]) : dy[i];
    float d = s * (g - mg - (x[i] - m) * s * mgx);
    if (flags & LN_SKIP) d += skip[i];
    dx[i] = d;
  }
}

// Per group g of group_rows rows: d_weight[g, c] (+)= sum_r d_out[r, c] * xhat[r, c] and
// d_bias[g, c] (+)= sum_r d_out[r, c] (d_scale and d_shift of the modulation).
__kernel void layernorm_backward_params(TENSOR(d_weight), TENSOR(d_bias), TENSOR(d_out),
                                        TENSOR(in), TENSOR(mean), TENSOR(rstd), const int groups,
                                        const int group_rows, const int C, const int stride,
                                        const int flags) {
  BIND(d_weight); BIND(d_bias); BIND(d_out); BIND(in); BIND(mean); BIND(rstd);
  int grp, c, w;
  if (!block16_of_group(groups, C, &grp, &c, &w)) return;
  float16 sw = 0.0f, sb = 0.0f;
  for (int r = grp * group_rows; r < (grp + 1) * group_rows; ++r) {
    const size_t i = (size_t)r * C + c;
    const float16 g = load16(d_out + i, w);
    sw += g * (load16(in + i, w) - mean[r]) * rstd[r];
    sb += g;
  }
  const size_t k = (size_t)grp * stride + c;
  const bool add = flags & LN_ACCUMULATE;
  if (flags & LN_WEIGHT) store16(add ? load16(d_weight + k, w) + sw : sw, d_weight + k, w);
  if (flags & LN_BIAS) store16(add ? load16(d_bias + k, w) + sb : sb, d_bias + k, w);
}
