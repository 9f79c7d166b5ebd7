// Head layout changes around attention's batched GEMMs: tokens [B, L, H*Dh] (rows `stride` apart,
// so q, k and v can be read from one fused projection) <-> head-major [B, H, L, Dh], which makes
// every (batch, head) pair one dense matrix a fixed stride apart. One work-item per (b, h, l)
// copies that head's Dh contiguous floats in 16-float blocks.
#include "block16.clh"

void head_copy(__global float* dst, __global const float* src, const int Dh) {
  for (int d = 0; d < Dh; d += 16) {
    const int w = min(16, Dh - d);
    store16(load16(src + d, w), dst + d, w);
  }
}

// The token-layout offset of head row r = (b * H + h) * L + l.
int token_offset(const int r, const int L, const int H, const int Dh, const int stride) {
  const int l = r % L, bh = r / L;
  return ((bh / H) * L + l) * stride + (bh % H) * Dh;
}

__kernel void attention_split_heads(TENSOR(out), TENSOR(in), const int B, const int L,
                                    const int H, const int Dh, const int stride) {
  BIND(out); BIND(in);
  const int r = get_global_id(0);
  if (r >= B * H * L) return;
  head_copy(out + (size_t)r * Dh, in + token_offset(r, L, H, Dh, stride), Dh);
}

__kernel void attention_merge_heads(TENSOR(out), TENSOR(in), const int B, const int L,
                                    const int H, const int Dh, const int stride) {
  BIND(out); BIND(in);
  const int r = get_global_id(0);
  if (r >= B * H * L) return;
  head_copy(out + token_offset(r, L, H, Dh, stride), in + (size_t)r * Dh, Dh);
}
