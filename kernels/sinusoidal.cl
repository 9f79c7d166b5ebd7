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
// dim / 2; an odd dim leaves its last column zero. One work-item per TIMESTEP_LANES consecutive
// frequencies, evaluated as one vector: PoCL runs a scalar exp and sincos once per work-item,
// not vectorised across work-items (about 35 ns per frequency on the 2-core EPYC), and its
// vector forms run SLEEF's SIMD routines (98 rows of 256: 0.48 -> 0.05 ms).
#define TIMESTEP_LANES 16
__kernel void timestep_embedding(TENSOR(out), TENSOR(t), const int n, const int dim) {
  BIND(out); BIND(t);
  const int group = get_global_id(0), row = get_global_id(1);
  const int freqs = dim / 2, first = group * TIMESTEP_LANES;  // `half` is a type name in OpenCL C
  if (row >= n) return;
  if (group == 0 && (dim & 1)) out[row * dim + dim - 1] = 0.0f;
  if (first >= freqs) return;
  const float16 i = (float16)(first) + (float16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const float16 angle = t[row] * exp(-LN_10000 * i / (float)freqs);
  float16 cosine;
  const float16 sine = sincos(angle, &cosine);
  __global float* const cos_out = out + row * dim + first;
  __global float* const sin_out = cos_out + freqs;
  if (first + TIMESTEP_LANES <= freqs) {
    vstore16(cosine, 0, cos_out);
    vstore16(sine, 0, sin_out);
    return;
  }
  float cos_lanes[TIMESTEP_LANES], sin_lanes[TIMESTEP_LANES];  // the last, partial group
  vstore16(cosine, 0, cos_lanes);
  vstore16(sine, 0, sin_lanes);
  for (int k = 0; k < freqs - first; ++k) {
    cos_out[k] = cos_lanes[k];
    sin_out[k] = sin_lanes[k];
  }
}
