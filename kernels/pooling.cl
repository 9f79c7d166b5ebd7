// Masked mean over time of [B, T, C]: frames t < lengths[b] (clamped to [0, T]) count; a sample of
// length 0 gives zeros. One work-item per (sample, block of 16 channels) walks the frames.
#include "block16.clh"

__kernel void masked_mean_forward(TENSOR(out), TENSOR(in), ITENSOR(lengths), const int B,
                                  const int T, const int C) {
  BIND(out); BIND(in); BIND_INT(lengths);
  int b, c, w;
  if (!block16_of_group(B, C, &b, &c, &w)) return;
  const int n = clamp(lengths[b], 0, T);
  float16 s = 0.0f;
  for (int t = 0; t < n; ++t) s += load16(in + (b * T + t) * C + c, w);
  store16(n > 0 ? s / (float)n : s, out + b * C + c, w);
}

// d_in[b, t, c] = d_out[b, c] / n for t < n, else 0 (overwrites).
__kernel void masked_mean_backward(TENSOR(d_in), TENSOR(d_out), ITENSOR(lengths), const int B,
                                   const int T, const int C) {
  BIND(d_in); BIND(d_out); BIND_INT(lengths);
  int b, c, w;
  if (!block16_of_group(B, C, &b, &c, &w)) return;
  const int n = clamp(lengths[b], 0, T);
  const float16 g = n > 0 ? load16(d_out + b * C + c, w) / (float)n : (float16)0.0f;
  for (int t = 0; t < T; ++t) store16(t < n ? g : (float16)0.0f, d_in + (b * T + t) * C + c, w);
}
