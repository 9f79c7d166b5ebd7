// Dropout and noise from the Philox stream. One work-item per sixteen Philox blocks (64 elements,
// philox_stream_blocks). dropout_backward is this same kernel applied to the gradient: the same
// (seed, offset) regenerates the same mask, so no mask is stored.
#include "philox.clh"

// A work-item's elements are tensor elements first .. first + 63, as four float16 chunks; the
// first and last work-items of a launch may reach outside [0, n), where nothing is read (0
// instead) or written.
inline void load64(__global const float* x, long first, int n, float16 v[4]) {
  if (first >= 0 && first + 64 <= n) {
    for (int k = 0; k < 4; ++k) v[k] = vload16(k, x + first);
    return;
  }
  float t[64];
  for (int i = 0; i < 64; ++i) t[i] = first + i >= 0 && first + i < n ? x[first + i] : 0.0f;
  for (int k = 0; k < 4; ++k) v[k] = vload16(k, t);
}

inline void store64(__global float* x, long first, int n, const float16 v[4]) {
  if (first >= 0 && first + 64 <= n) {
    for (int k = 0; k < 4; ++k) vstore16(v[k], k, x + first);
    return;
  }
  float t[64];
  for (int k = 0; k < 4; ++k) vstore16(v[k], k, t);
  for (int i = 0; i < 64; ++i)
    if (first + i >= 0 && first + i < n) x[first + i] = t[i];
}

// From lane-per-block values (lane b of a, b, c, d: words 0, 1, 2, 3 of block b) to element
// order: chunk k holds blocks 4k .. 4k + 3.
inline float16 interleave4(float4 a, float4 b, float4 c, float4 d) {
  float16 r;
  r.s048c = a;
  r.s159d = b;
  r.s26ae = c;
  r.s37bf = d;
  return r;
}

inline void to_elements(float16 a, float16 b, float16 c, float16 d, float16 v[4]) {
  v[0] = interleave4(a.s0123, b.s0123, c.s0123, d.s0123);
  v[1] = interleave4(a.s4567, b.s4567, c.s4567, d.s4567);
  v[2] = interleave4(a.s89ab, b.s89ab, c.s89ab, d.s89ab);
  v[3] = interleave4(a.scdef, b.scdef, c.scdef, d.scdef);
}

// This work-item's 64 stream uniforms in element order; returns the tensor index of the first.
inline long stream_uniforms(ulong seed, ulong offset, float16 u[4]) {
  long first;
  uint16 x, y, z, w;
  philox_stream_blocks(seed, offset, &first, &x, &y, &z, &w);
  to_elements(philox_uniform(x), philox_uniform(y), philox_uniform(z), philox_uniform(w), u);
  return first;
}

__kernel void dropout_forward(TENSOR(out), TENSOR(in), const int n, const float p,
                              const float scale, const ulong seed, const ulong offset) {
  BIND(out); BIND(in);
  float16 u[4], v[4];
  const long first = stream_uniforms(seed, offset, u);
  load64(in, first, n, v);
  for (int k = 0; k < 4; ++k) v[k] = select((float16)(0.0f), v[k] * scale, u[k] >= p);
  store64(out, first, n, v);
}

// out = residual + dropout(in) in one pass: the kept product is rounded before the sum (no
// contraction), as in the two-kernel form and the host twin.
__kernel void dropout_add_forward(TENSOR(out), TENSOR(residual), TENSOR(in), const int n,
                                  const float p, const float scale, const ulong seed,
                                  const ulong offset) {
#pragma OPENCL FP_CONTRACT OFF
  BIND(out); BIND(residual); BIND(in);
  float16 u[4], v[4], r[4];
  const long first = stream_uniforms(seed, offset, u);
  load64(in, first, n, v);
  load64(residual, first, n, r);
  for (int k = 0; k < 4; ++k) v[k] = r[k] + select((float16)(0.0f), v[k] * scale, u[k] >= p);
  store64(out, first, n, v);
}

// Box-Muller's logarithm and cosine/sine on the Philox grids, in a few vector instructions (PoCL's
// log, cospi and sinpi cost most of the kernel): errors below 1e-7 relative, far inside the
// float reference bound.

// ln u for u in (0, 1]: u = m 2^e with m in [sqrt(1/2), sqrt(2)), ln m = 2 atanh(s),
// s = (m - 1) / (m + 1), |s| <= 0.172, by its series to s^9 (next term < 3e-9 relative).
inline float16 box_muller_log(float16 u) {
  const int16 bits = as_int16(u);
  float16 m = as_float16((bits & 0x007fffff) | 0x3f800000);  // [1, 2)
  const int16 big = m > 1.41421356f;                         // -1 where true
  m = select(m, 0.5f * m, big);
  const float16 e = convert_float16((bits >> 23) - 127 - big);
  const float16 s = (m - 1.0f) / (m + 1.0f), s2 = s * s;
  const float16 series =
      1.0f + s2 * (1.0f / 3 + s2 * (1.0f / 5 + s2 * (1.0f / 7 + s2 * (1.0f / 9))));
  return e * 0.693147180559945f + 2.0f * s * series;
}

// cos(pi t) (returned) and sin(pi t) for t in [0, 2]: the quadrant q = rint(2t) comes off
// exactly (t is on a 2^-23 grid), Taylor polynomials to x^9 / x^10 cover |pi r| <= pi/4
// (error < 3e-8), and the quadrant rotates (cos, sin) of the remainder.
inline float16 box_muller_cospi(float16 t, float16* sine) {
  const float16 q = rint(2.0f * t);
  const float16 x = M_PI_F * (t - 0.5f * q), x2 = x * x;
  const float16 s = x * (1.0f + x2 * (-1.0f / 6 + x2 * (1.0f / 120 + x2 * (-1.0f / 5040 +
                                                                     x2 * (1.0f / 362880)))));
  const float16 c =
      1.0f + x2 * (-0.5f + x2 * (1.0f / 24 + x2 * (-1.0f / 720 + x2 * (1.0f / 40320 +
                                                                     x2 * (-1.0f / 3628800)))));
  const int16 k = convert_int16(q);
  const int16 odd = (k & 1) != 0, negate = (k & 2) != 0;
  const float16 cq = select(c, -s, odd), sq = select(s, c, odd);
  *sine = select(sq, -sq, negate);
  return select(cq, -cq, negate);
}

// Box-Muller on word pairs (0, 1) and (2, 3): each pair gives a cosine and a sine normal.
__kernel void gaussian_noise(TENSOR(out), const int n, const float mean, const float stddev,
                             const ulong seed, const ulong offset) {
  BIND(out);
  long first;
  uint16 x, y, z, w;
  philox_stream_blocks(seed, offset, &first, &x, &y, &z, &w);
  const float16 radius01 = sqrt(-2.0f * box_muller_log(philox_uniform_open0(x)));
  const float16 radius23 = sqrt(-2.0f * box_muller_log(philox_uniform_open0(z)));
  float16 sin01, sin23;
  const float16 cos01 = box_muller_cospi(2.0f * philox_uniform(y), &sin01);
  const float16 cos23 = box_muller_cospi(2.0f * philox_uniform(w), &sin23);
  float16 v[4];
  to_elements(radius01 * cos01, radius01 * sin01, radius23 * cos23, radius23 * sin23, v);
  for (int k = 0; k < 4; ++k) v[k] = mean + stddev * v[k];
  store64(out, first, n, v);
}

__kernel void uniform_noise(TENSOR(out), const int n, const float lo, const float hi,
                            const ulong seed, const ulong offset) {
  BIND(out);
  float16 v[4];
  const long first = stream_uniforms(seed, offset, v);
  for (int k = 0; k < 4; ++k) v[k] = lo + (hi - lo) * v[k];
  store64(out, first, n, v);
}
