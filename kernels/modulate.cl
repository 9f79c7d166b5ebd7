// adaLN modulation and gated residual, broadcasting per-sample [B, C] conditioning over the L
// tokens of x [B, L, C]. Conditioning rows are `stride` apart, so shift/scale/gate can be read in
// place from one [B, k*C] adaLN projection. One work-item per (sample, band of MOD_BAND 16-column
// blocks) walks the L tokens, reading each token's band as one contiguous run (single 16-column
// blocks, a 64-byte piece per 4 KiB row, ran at about half of STREAM on PoCL). The gradients of
// the conditioning (sums over L, in token order) are accumulated in their output rows, which
// stay in cache, so they are deterministic without atomics and come out of the same loop as d_x.
#include "block16.clh"

#define MOD_BAND 16  // blocks per work-item: 1 KiB of each token row (src/ops/modulate.cpp)

__kernel void modulate_forward(TENSOR(out), TENSOR(x), TENSOR(shift), TENSOR(scale), const int B,
                               const int L, const int C, const int stride) {
  BIND(out); BIND(x); BIND(shift); BIND(scale);
  int b, c0, c1;
  if (!band_of_group(B, C, MOD_BAND, &b, &c0, &c1)) return;
  const int k = b * stride;
  for (int l = 0; l < L; ++l) {
    const int i = (b * L + l) * C;
    for (int c = c0; c < c1; c += 16) {
      const int w = min(16, c1 - c);
      const float16 a = 1.0f + load16(scale + k + c, w);
      store16(load16(x + i + c, w) * a + load16(shift + k + c, w), out + i + c, w);
    }
  }
}

// Overwrites d_x, d_shift and d_scale.
__kernel void modulate_backward(TENSOR(d_x), TENSOR(d_shift), TENSOR(d_scale), TENSOR(d_out),
                                TENSOR(x), TENSOR(scale), const int B, const int L, const int C,
                                const int stride) {
  BIND(d_x); BIND(d_shift); BIND(d_scale); BIND(d_out); BIND(x); BIND(scale);
  int b, c0, c1;
  if (!band_of_group(B, C, MOD_BAND, &b, &c0, &c1)) return;
  const int k = b * stride;
  for (int l = 0; l < L; ++l) {
    const int i = (b * L + l) * C;
    for (int c = c0; c < c1; c += 16) {
      const int w = min(16, c1 - c);
      const float16 g = load16(d_out + i + c, w);
      const float16 ds = l ? load16(d_shift + k + c, w) : 0.0f;
      const float16 dsc = l ? load16(d_scale + k + c, w) : 0.0f;
      store16(ds + g, d_shift + k + c, w);
      store16(dsc + g * load16(x + i + c, w), d_scale + k + c, w);
      store16(g * (1.0f + load16(scale + k + c, w)), d_x + i + c, w);
    }
  }
}

// out = residual + gate * x (out may be residual: each element is read before it is written).
__kernel void gate_residual_forward(TENSOR(out), TENSOR(residual), TENSOR(x), TENSOR(gate),
                                    const int B, const int L, const int C, const int stride) {
  BIND(out); BIND(residual); BIND(x); BIND(gate);
  int b, c0, c1;
  if (!band_of_group(B, C, MOD_BAND, &b, &c0, &c1)) return;
  const int k = b * stride;
  for (int l = 0; l < L; ++l) {
    const int i = (b * L + l) * C;
    for (int c = c0; c < c1; c += 16) {
      const int w = min(16, c1 - c);
      store16(load16(residual + i + c, w) + load16(gate + k + c, w) * load16(x + i + c, w),
              out + i + c, w);
    }
  }
}

// d_x = gate * d_residual; d_gate = sum_l d_residual * x (both overwrite).
__kernel void gate_residual_backward(TENSOR(d_x), TENSOR(d_gate), TENSOR(d_residual), TENSOR(x),
                                     TENSOR(gate), const int B, const int L, const int C,
                                     const int stride) {
  BIND(d_x); BIND(d_gate); BIND(d_residual); BIND(x); BIND(gate);
  int b, c0, c1;
  if (!band_of_group(B, C, MOD_BAND, &b, &c0, &c1)) return;
  const int k = b * stride;
  for (int l = 0; l < L; ++l) {
    const int i = (b * L + l) * C;
    for (int c = c0; c < c1; c += 16) {
      const int w = min(16, c1 - c);
      const float16 g = load16(d_residual + i + c, w);
      const float16 dg = l ? load16(d_gate + k + c, w) : 0.0f;
      store16(dg + g * load16(x + i + c, w), d_gate + k + c, w);
      store16(g * load16(gate + k + c, w), d_x + i + c, w);
    }
  }
}
