// Softmax over the last dimension, one work-item per row with float16 vectors. Rows that are
// entirely -inf (fully masked) give zeros rather than NaN. The masked variant serves attention's
// key-padding mask: only the first lengths[row / rows_per_length] entries of a row take part, the
// rest are written as zeros, so the shared backward needs no mask (its gradient vanishes where
// the output is zero).
#include "block16.clh"

// In place is allowed (out == in): every entry is read before it is written. Full blocks of 16
// go as vectors, the ragged end of the valid entries as scalars (a zero-padded block would add
// exp(-max) terms to the sum).
void softmax_row(__global float* out, __global const float* in, const int valid, const int cols) {
  const int vec_end = valid & ~15;
  float16 mv = -INFINITY;
  for (int j = 0; j < vec_end; j += 16) mv = fmax(mv, vload16(0, in + j));
  float m = hmax16(mv);
  for (int j = vec_end; j < valid; ++j) m = fmax(m, in[j]);
  if (m == -INFINITY) {
    for (int j = 0; j < cols; j += 16) store16(0.0f, out + j, min(16, cols - j));
    return;
  }
  float16 sv = 0.0f;
  for (int j = 0; j < vec_end; j += 16) {
    const float16 e = exp(vload16(0, in + j) - m);
    vstore16(e, 0, out + j);
    sv += e;
  }
  float s = hsum16(sv);
  for (int j = vec_end; j < valid; ++j) {
    const float e = exp(in[j] - m);
    out[j] = e;
    s += e;
  }
  const float inv = 1.0f / s;
  for (int j = 0; j < vec_end; j += 16) vstore16(vload16(0, out + j) * inv, 0, out + j);
  for (int j = vec_end; j < valid; ++j) out[j] *= inv;
  for (int j = valid; j < cols; ++j) out[j] = 0.0f;
}

__kernel void softmax_forward(TENSOR(out), TENSOR(in), const int rows, const int cols) {
  BIND(out); BIND(in);
  const int r = get_global_id(0);
  if (r >= rows) return;
  softmax_row(out + (size_t)r * cols, in + (size_t)r * cols, cols, cols);
}

// lengths are clamped to [0, cols].
__kernel void softmax_masked_forward(TENSOR(out), TENSOR(in), ITENSOR(lengths), const int rows,
                                     const int cols, const int rows_per_length) {
  BIND(out); BIND(in); BIND_INT(lengths);
  const int r = get_global_id(0);
  if (r >= rows) return;
  const int valid = clamp(lengths[r / rows_per_length], 0, cols);
  softmax_row(out + (size_t)r * cols, in + (size_t)r * cols, valid, cols);
}

// Through softmax then dropout, kept = dropout(out): with the mask m, d_in = out * (m * d_kept -
// <m * d_kept, out>), and since m * out = kept that is kept * d_kept - out * <d_kept, kept>: no
// mask needed. Overwrites; d_in == d_kept is allowed.
__kernel void softmax_dropout_backward(TENSOR(d_in), TENSOR(d_kept), TENSOR(out), TENSOR(kept),
                                       const int rows, const int cols) {
  BIND(d_in); BIND(d_kept); BIND(out); BIND(kept);
  const int r = get_global_id(0);
  if (r >= rows) return;
  const size_t row = (size_t)r * cols;
  float16 acc = 0.0f;
  for (int j = 0; j < cols; j += 16) {
    const int w = min(16, cols - j);
    acc += load16(d_kept + row + j, w) * load16(kept + row + j, w);
  }
  const float dot = hsum16(acc);
  for (int j = 0; j < cols; j += 16) {
    const int w = min(16, cols - j);
    const float16 g = load16(kept + row + j, w) * load16(d_kept + row + j, w) -
                      load16(out + row + j, w) * dot;
    store16(g, d_in + row + j, w);
  }
}

// d_in = out * (d_out - <d_out, out>) (overwrites; d_in == d_out is allowed).
__kernel void softmax_backward(TENSOR(d_in), TENSOR(d_out), TENSOR(out), const int rows,
                               const int cols) {
  BIND(d_in); BIND(d_out); BIND(out);
  const int r = get_global_id(0);
  if (r >= rows) return;
  __global const float* y = out + (size_t)r * cols;
  __global const float* dy = d_out + (size_t)r * cols;
  __global float* dx = d_in + (size_t)r * cols;
  float16 acc = 0.0f;
  for (int j = 0; j < cols; j += 16) {
    const int w = min(16, cols - j);
    acc += load16(dy + j, w) * load16(y + j, w);
  }
  const float dot = hsum16(acc);
  for (int j = 0; j < cols; j += 16) {
    const int w = min(16, cols - j);
    store16(load16(y + j, w) * (load16(dy + j, w) - dot), dx + j, w);
  }
}
