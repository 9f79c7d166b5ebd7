// Nearest-neighbour x2 along time, [B, T, C] -> [B, 2T, C]. Output row r (of B * 2T) copies input
// row r / 2: batch boundaries line up because 2T is even. One work-item per element.

__kernel void upsample2x_forward(TENSOR(out), TENSOR(in), const int n_out, const int channels) {
  BIND(out); BIND(in);
  const int i = get_global_id(0);
  if (i < n_out) out[i] = in[i / channels / 2 * channels + i % channels];
}

// Each input frame receives the sum of its two output frames.
__kernel void upsample2x_backward(TENSOR(d_in), TENSOR(d_out), const int n_in, const int channels) {
  BIND(d_in); BIND(d_out);
  const int i = get_global_id(0);
  if (i >= n_in) return;
  const int first = i / channels * 2 * channels + i % channels;
  d_in[i] = d_out[first] + d_out[first + channels];
}
