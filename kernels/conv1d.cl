// 1-D convolution over time-major [B, T, C] tensors, lowered to GEMMs through im2col. A column
// row (b, t_out) is K blocks of C_in: block k holds in[b, t_out * stride - padding + k * dilation]
// or zeros outside [0, T_in). Work-items own whole channel rows (see rows.clh).
#include "rows.clh"

// Block k of column row (b, t_out); one work-item per (row, k).
__kernel void conv1d_im2col(TENSOR(col), TENSOR(in), const int batch, const int t_in,
                            const int c_in, const int t_out, const int taps, const int stride,
                            const int padding, const int dilation) {
  BIND(col); BIND(in);
  const int id = get_global_id(0);
  if (id >= batch * t_out * taps) return;
  const int row = id / taps, k = id - row * taps;
  const int b = row / t_out, t_o = row - b * t_out;
  const int t = t_o * stride - padding + k * dilation;
  __global float* dst = col + (long)id * c_in;
  if (t >= 0 && t < t_in)
    row_copy(dst, in + ((long)b * t_in + t) * c_in, c_in);
  else
    row_fill(dst, 0.0f, c_in);
}

// The adjoint of im2col as a gather: d_in[b, t, :] sums the column blocks (t_out, k) that read
// (b, t), i.e. t_out * stride = t + padding - k * dilation, in increasing k. One work-item per
// input row.
__kernel void conv1d_col2im(TENSOR(d_in), TENSOR(d_col), const int batch, const int t_in,
                            const int c_in, const int t_out, const int taps, const int stride,
                            const int padding, const int dilation) {
  BIND(d_in); BIND(d_col);
  const int row = get_global_id(0);
  if (row >= batch * t_in) return;
  const int b = row / t_in, t = row - b * t_in;
  __global float* dst = d_in + (long)row * c_in;
  int used = 0;  // the first contribution overwrites, the rest accumulate (in cache)
  for (int k = 0; k < taps; ++k) {
    const int shifted = t + padding - k * dilation;
    if (shifted < 0 || shifted % stride != 0 || shifted / stride >= t_out) continue;
    __global const float* src = d_col + (((long)b * t_out + shifted / stride) * taps + k) * c_in;
    if (used++ == 0)
      row_copy(dst, src, c_in);
    else
      row_add(dst, src, c_in);
  }
  if (used == 0) row_fill(dst, 0.0f, c_in);
}
