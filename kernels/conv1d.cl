// 1-D convolution over time-major [B, T, C] tensors, lowered to GEMMs through im2col. A column
// row (b, t_out) is K blocks of C_in: block k holds in[b, t_out * stride - padding + k * dilation]
// or zeros outside [0, T_in).

// col[(b, t_out), k * C_in + c]; one work-item per column element (id0 = k * C_in + c).
__kernel void conv1d_im2col(TENSOR(col), TENSOR(in), const int batch, const int t_in,
                            const int c_in, const int t_out, const int taps, const int stride,
                            const int padding, const int dilation) {
  BIND(col); BIND(in);
  const int j = get_global_id(0), row = get_global_id(1);
  const int width = taps * c_in;
  if (j >= width || row >= batch * t_out) return;
  const int k = j / c_in, c = j - k * c_in;
  const int b = row / t_out, t_o = row - b * t_out;
  const int t = t_o * stride - padding + k * dilation;
  col[(long)row * width + j] = (t >= 0 && t < t_in) ? in[((long)b * t_in + t) * c_in + c] : 0.0f;
}

// The adjoint of im2col as a gather: d_in[b, t, c] sums d_col over every (t_out, k) that read
// (b, t, c), i.e. t_out * stride = t + padding - k * dilation. One work-item per input element.
__kernel void conv1d_col2im(TENSOR(d_in), TENSOR(d_col), const int batch, const int t_in,
                            const int c_in, const int t_out, const int taps, const int stride,
                            const int padding, const int dilation) {
  BIND(d_in); BIND(d_col);
  const int c = get_global_id(0), row = get_global_id(1);
  if (c >= c_in || row >= batch * t_in) return;
  const int b = row / t_in, t = row - b * t_in;
  const int width = taps * c_in;
  float s = 0.0f;
  for (int k = 0; k < taps; ++k) {
    const int shifted = t + padding - k * dilation;
    if (shifted < 0 || shifted % stride != 0) continue;
    const int t_o = shifted / stride;
    if (t_o < t_out) s += d_col[((long)b * t_out + t_o) * width + k * c_in + c];
  }
  d_in[(long)row * c_in + c] = s;
}
