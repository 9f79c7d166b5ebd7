// Nearest-neighbour x2 along time, [B, T, C] -> [B, 2T, C]. Input row r (of B * T) becomes output
// rows 2r and 2r + 1: batch boundaries line up because 2T is even. A 2-D grid (channel, input row)
// needs no integer division, which does not vectorise on CPUs.

__kernel void upsample2x_forward(TENSOR(out), TENSOR(in), const int rows_in, const int channels) {
  BIND(out); BIND(in);
  const int c = get_global_id(0), r = get_global_id(1);
  if (c >= channels || r >= rows_in) return;
  const float v = in[r * channels + c];
  out[2 * r * channels + c] = v;
  out[(2 * r + 1) * channels + c] = v;
}

// Each input frame receives the sum of its two output frames.
__kernel void upsample2x_backward(TENSOR(d_in), TENSOR(d_out), const int rows_in,
                                  const int channels) {
  BIND(d_in); BIND(d_out);
  const int c = get_global_id(0), r = get_global_id(1);
  if (c >= channels || r >= rows_in) return;
  d_in[r * channels + c] = d_out[2 * r * channels + c] + d_out[(2 * r + 1) * channels + c];
}
