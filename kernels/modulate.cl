// adaLN modulation and gated residual, broadcasting per-sample [B, C] conditioning over the L
// tokens of x [B, L, C]. Conditioning rows are `stride` apart, so shift/scale/gate can be read in
// place from one [B, k*C] adaLN projection. One work-item per (sample, block of 16 channels)
// walks the L tokens: the conditioning is loaded once, and the gradients of the conditioning
// (sums over L) are deterministic without atomics and come out of the same loop as d_x.
#include "block16.clh"

__kernel void modulate_forward(TENSOR(out), TENSOR(x), TENSOR(shift), TENSOR(scale), const int B,
                               const int L, const int C, const int stride) {
  BIND(out); BIND(x); BIND(shift); BIND(scale);
  int b, c, w;
  if (!block16_of_group(B, C, &b, &c, &w)) return;
  const int k = b * stride + c;
  const float16 a = 1.0f + load16(scale + k, w), sh = load16(shift + k, w);
  for (int l = 0; l < L; ++l) {
    const int i = (b * L + l) * C + c;
    store16(load16(x + i, w) * a + sh, out + i, w);
  }
}

// Overwrites d_x, d_shift and d_scale.
__kernel void modulate_backward(TENSOR(d_x), TENSOR(d_shift), TENSOR(d_scale), TENSOR(d_out),
                                TENSOR(x), TENSOR(scale), const int B, const int L, const int C,
                                const int stride) {
  BIND(d_x); BIND(d_shift); BIND(d_scale); BIND(d_out); BIND(x); BIND(scale);
  int b, c, w;
  if (!block16_of_group(B, C, &b, &c, &w)) return;
  const int k = b * stride + c;
  const float16 a = 1.0f + load16(scale + k, w);
  float16 ds = 0.0f, dsc = 0.0f;
  for (int l = 0; l < L; ++l) {
    const int i = (b * L + l) * C + c;
    const float16 g = load16(d_out + i, w);
    ds += g;
    dsc += g * load16(x + i, w);
    store16(g * a, d_x + i, w);
  }
  store16(ds, d_shift + k, w);
  store16(dsc, d_scale + k, w);
}

// out = residual + gate * x (out may be residual: each element is read before it is written).
__kernel void gate_residual_forward(TENSOR(out), TENSOR(residual), TENSOR(x), TENSOR(gate),
                                    const int B, const int L, const int C, const int stride) {
  BIND(out); BIND(residual); BIND(x); BIND(gate);
  int b, c, w;
  if (!block16_of_group(B, C, &b, &c, &w)) return;
  const float16 gt = load16(gate + b * stride + c, w);
  for (int l = 0; l < L; ++l) {
    const int i = (b * L + l) * C + c;
    store16(load16(residual + i, w) + gt * load16(x + i, w), out + i, w);
  }
}

// d_x = gate * d_residual; d_gate = sum_l d_residual * x (both overwrite).
__kernel void gate_residual_backward(TENSOR(d_x), TENSOR(d_gate), TENSOR(d_residual), TENSOR(x),
                                     TENSOR(gate), const int B, const int L, const int C,
                                     const int stride) {
  BIND(d_x); BIND(d_gate); BIND(d_residual); BIND(x); BIND(gate);
  int b, c, w;
  if (!block16_of_group(B, C, &b, &c, &w)) return;
  const int k = b * stride + c;
  const float16 gt = load16(gate + k, w);
  float16 dg = 0.0f;
  for (int l = 0; l < L; ++l) {
    const int i = (b * L + l) * C + c;
    const float16 g = load16(d_residual + i, w);
    dg += g * load16(x + i, w);
    store16(g * gt, d_x + i, w);
  }
  store16(dg, d_gate + k, w);
}
