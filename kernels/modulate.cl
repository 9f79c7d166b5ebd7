// adaLN modulation and gated residual, broadcasting per-sample [B, C] conditioning over the L
// tokens of x [B, L, C]. Conditioning rows are `stride` apart, so shift/scale/gate can be read in
// place from one [B, k*C] adaLN projection. Gradients of the conditioning are sums over L, one
// work-item per (b, c) looping over l: deterministic without atomics, and d_x comes out of the
// same loop.

__kernel void modulate_forward(TENSOR(out), TENSOR(x), TENSOR(shift), TENSOR(scale), const int B,
                               const int L, const int C, const int stride) {
  BIND(out); BIND(x); BIND(shift); BIND(scale);
  const int i = get_global_id(0);
  if (i >= B * L * C) return;
  const int c = i % C, b = i / (L * C);
  const int k = b * stride + c;
  out[i] = x[i] * (1.0f + scale[k]) + shift[k];
}

// Overwrites d_x, d_shift and d_scale.
__kernel void modulate_backward(TENSOR(d_x), TENSOR(d_shift), TENSOR(d_scale), TENSOR(d_out),
                                TENSOR(x), TENSOR(scale), const int B, const int L, const int C,
                                const int stride) {
  BIND(d_x); BIND(d_shift); BIND(d_scale); BIND(d_out); BIND(x); BIND(scale);
  const int j = get_global_id(0);
  if (j >= B * C) return;
  const int b = j / C, c = j % C;
  const int k = b * stride + c;
  const float a = 1.0f + scale[k];
  float ds = 0.0f, dsc = 0.0f;
  for (int l = 0; l < L; ++l) {
    const int i = (b * L + l) * C + c;
    const float g = d_out[i];
    ds += g;
    dsc += g * x[i];
    d_x[i] = g * a;
  }
  d_shift[k] = ds;
  d_scale[k] = dsc;
}

// residual += gate * x.
__kernel void gate_residual_forward(TENSOR(residual), TENSOR(x), TENSOR(gate), const int B,
                                    const int L, const int C, const int stride) {
  BIND(residual); BIND(x); BIND(gate);
  const int i = get_global_id(0);
  if (i >= B * L * C) return;
  const int c = i % C, b = i / (L * C);
  residual[i] += gate[b * stride + c] * x[i];
}

// d_x = gate * d_residual; d_gate = sum_l d_residual * x (both overwrite).
__kernel void gate_residual_backward(TENSOR(d_x), TENSOR(d_gate), TENSOR(d_residual), TENSOR(x),
                                     TENSOR(gate), const int B, const int L, const int C,
                                     const int stride) {
  BIND(d_x); BIND(d_gate); BIND(d_residual); BIND(x); BIND(gate);
  const int j = get_global_id(0);
  if (j >= B * C) return;
  const int b = j / C, c = j % C;
  const int k = b * stride + c;
  const float gt = gate[k];
  float dg = 0.0f;
  for (int l = 0; l < L; ++l) {
    const int i = (b * L + l) * C + c;
    const float g = d_residual[i];
    dg += g * x[i];
    d_x[i] = g * gt;
  }
  d_gate[k] = dg;
}
