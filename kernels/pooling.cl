// Masked mean over time of [B, T, C]: frames t < lengths[b] (clamped to [0, T]) count; a sample of
// length 0 gives zeros.
#include "block16.clh"

// One work-item per (sample, block of 16 channels) walks the frames.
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

// d_in[b, t, c] = d_out[b, c] / n for t < n, else 0 (overwrites). One work-item per frame (b, t)
// writes its whole row: work-items walking the frames of a 16-channel column stored with a stride
// of C and ran at half of STREAM.
__kernel void masked_mean_backward(TENSOR(d_in), TENSOR(d_out), ITENSOR(lengths), const int B,
                                   const int T, const int C) {
  BIND(d_in); BIND(d_out); BIND_INT(lengths);
  const int row = get_global_id(0);
  if (row >= B * T) return;
  const int b = row / T, t = row - b * T;
  const int n = clamp(lengths[b], 0, T);
  __global float* dx = d_in + (size_t)row * C;
  for (int c = 0; c < C; c += 16) {
    const int w = min(16, C - c);
    store16(t < n ? load16(d_out + b * C + c, w) / (float)n : (float16)0.0f, dx + c, w);
  }
}
