// Head layout changes around attention's batched GEMMs: tokens [B, L, H*Dh] (rows `stride` apart,
// so q, k and v can be read from one fused projection) <-> head-major [B, H, L, Dh], which makes
// every (batch, head) pair one dense matrix a fixed stride apart. One work-item per element of the
// destination.

__kernel void attention_split_heads(TENSOR(out), TENSOR(in), const int B, const int L,
                                    const int H, const int Dh, const int stride) {
  BIND(out); BIND(in);
  const int i = get_global_id(0);
  if (i >= B * H * L * Dh) return;
  const int d = i % Dh, l = (i / Dh) % L, h = (i / (Dh * L)) % H, b = i / (Dh * L * H);
  out[i] = in[(b * L + l) * stride + h * Dh + d];
}

__kernel void attention_merge_heads(TENSOR(out), TENSOR(in), const int B, const int L,
                                    const int H, const int Dh, const int stride) {
  BIND(out); BIND(in);
  const int i = get_global_id(0);
  const int HD = H * Dh;
  if (i >= B * L * HD) return;
  const int d = i % Dh, h = (i / Dh) % H, l = (i / HD) % L, b = i / (HD * L);
  out[(b * L + l) * stride + h * Dh + d] = in[((b * H + h) * L + l) * Dh + d];
}
