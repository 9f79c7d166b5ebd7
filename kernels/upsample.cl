// Nearest-neighbour x2 along time, [B, T, C] -> [B, 2T, C]. Input row r (of B * T) becomes output
// rows 2r and 2r + 1: batch boundaries line up because 2T is even. One work-item per input row
// (rows.clh) needs no integer division and keeps PoCL's float4 loads and stores.
#include "rows.clh"

__kernel void upsample2x_forward(TENSOR(out), TENSOR(in), const int rows_in, const int channels) {
  BIND(out); BIND(in);
  const int r = get_global_id(0);
  if (r >= rows_in) return;
  __global const float* x = in + (size_t)r * channels;
  __global float* y = out + (size_t)2 * r * channels;
  row_copy(y, x, channels);
  row_copy(y + channels, x, channels);
}

// Each input frame receives the sum of its two output frames (the second added from cache).
__kernel void upsample2x_backward(TENSOR(d_in), TENSOR(d_out), const int rows_in,
                                  const int channels) {
  BIND(d_in); BIND(d_out);
  const int r = get_global_id(0);
  if (r >= rows_in) return;
  __global const float* g = d_out + (size_t)2 * r * channels;
  __global float* dx = d_in + (size_t)r * channels;
  row_copy(dx, g, channels);
  row_add(dx, g + channels, channels);
}
