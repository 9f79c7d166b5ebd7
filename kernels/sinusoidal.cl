// Fixed sinusoidal tables, one work-item per element. Frequencies are formed in float the way the
// PyTorch originals form them (exp of a float product), so tables match theirs closely; the
// float angle limits the accuracy at large positions (its ulp at 5000 is 5e-4).

#define LN_10000 9.210340371976184f

// pe[p, c] for position start + p: channel pair i = c / 2 has frequency 10000^(-2i / D);
// even channels take the sine, odd channels the cosine.
__kernel void sinusoidal_positions(TENSOR(out), const int length, const int dim, const int start) {
  BIND(out);
  const int c = get_global_id(0), p = get_global_id(1);
  if (c >= dim || p >= length) return;
  const float freq = exp((float)(c & ~1) * (-LN_10000 / (float)dim));
  const float angle = (float)(start + p) * freq;
  out[p * dim + c] = (c & 1) ? cos(angle) : sin(angle);
}

// [cos(t f_i) for i < half, sin(t f_i) for i < half], f_i = exp(-ln(10000) i / half), half =
// dim / 2; an odd dim leaves its last column zero. One work-item per frequency writes its cosine
// and its sine from one sincos (work-item `half` zeroes the odd column): a work-item per column
// evaluated exp and a branch-divergent sin or cos for each.
__kernel void timestep_embedding(TENSOR(out), TENSOR(t), const int n, const int dim) {
  BIND(out); BIND(t);
  const int i = get_global_id(0), row = get_global_id(1);
  const int freqs = dim / 2;  // `half` is a type name in OpenCL C
  if (i > freqs || row >= n) return;
  if (i == freqs) {
    if (dim & 1) out[row * dim + dim - 1] = 0.0f;
    return;
  }
  const float angle = t[row] * exp(-LN_10000 * (float)i / (float)freqs);
  float cosine;
  const float sine = sincos(angle, &cosine);
  out[row * dim + i] = cosine;
  out[row * dim + freqs + i] = sine;
}
