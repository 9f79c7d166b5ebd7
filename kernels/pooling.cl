// Masked mean over time of [B, T, C]: frames t < lengths[b] (clamped to [0, T]) count; a sample of
// length 0 gives zeros.

__kernel void masked_mean_forward(TENSOR(out), TENSOR(in), ITENSOR(lengths), const int B,
                                  const int T, const int C) {
  BIND(out); BIND(in); BIND_INT(lengths);
  const int j = get_global_id(0);
  if (j >= B * C) return;
  const int b = j / C, c = j % C;
  const int n = clamp(lengths[b], 0, T);
  float s = 0.0f;
  for (int t = 0; t < n; ++t) s += in[(b * T + t) * C + c];
  out[j] = n > 0 ? s / n : 0.0f;
}

// d_in[b, t, c] = d_out[b, c] / n for t < n, else 0 (overwrites).
__kernel void masked_mean_backward(TENSOR(d_in), TENSOR(d_out), ITENSOR(lengths), const int B,
                                   const int T, const int C) {
  BIND(d_in); BIND(d_out); BIND_INT(lengths);
  const int i = get_global_id(0);
  if (i >= B * T * C) return;
  const int c = i % C, t = (i / C) % T, b = i / (C * T);
  const int n = clamp(lengths[b], 0, T);
  d_in[i] = t < n ? d_out[b * C + c] / n : 0.0f;
}
