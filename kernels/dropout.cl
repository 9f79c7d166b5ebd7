// Dropout and noise from the Philox stream. One work-item per Philox block (four elements).
// dropout_backward is this same kernel applied to the gradient: the same (seed, offset)
// regenerates the same mask, so no mask is stored.
#include "philox.clh"

// A work-item's block is tensor elements first .. first + 3; the first and last blocks of a
// launch may reach outside [0, n), where nothing is read (0 instead) or written.
inline float4 load_block(__global const float* x, long first, int n) {
  if (first >= 0 && first + 4 <= n) return vload4(0, x + first);
  float v[4];
  for (int w = 0; w < 4; ++w) v[w] = first + w >= 0 && first + w < n ? x[first + w] : 0.0f;
  return (float4)(v[0], v[1], v[2], v[3]);
}

inline void store_block(__global float* x, long first, int n, float4 value) {
  if (first >= 0 && first + 4 <= n) {
    vstore4(value, 0, x + first);
    return;
  }
  const float v[4] = {value.x, value.y, value.z, value.w};
  for (int w = 0; w < 4; ++w)
    if (first + w >= 0 && first + w < n) x[first + w] = v[w];
}

inline float4 block_uniform(const uint words[4]) {
  return (float4)(philox_uniform(words[0]), philox_uniform(words[1]), philox_uniform(words[2]),
                  philox_uniform(words[3]));
}

__kernel void dropout_forward(TENSOR(out), TENSOR(in), const int n, const float p,
                              const float scale, const ulong seed, const ulong offset) {
  BIND(out); BIND(in);
  uint words[4];
  long first;
  philox_stream_block(seed, offset, words, &first);
  const float4 kept = load_block(in, first, n) * scale;
  store_block(out, first, n, select((float4)(0.0f), kept, block_uniform(words) >= p));
}

// Box-Muller on word pairs (0, 1) and (2, 3): each pair gives a cosine and a sine normal.
__kernel void gaussian_noise(TENSOR(out), const int n, const float mean, const float stddev,
                             const ulong seed, const ulong offset) {
  BIND(out);
  uint words[4];
  long first;
  philox_stream_block(seed, offset, words, &first);
  float z[4];
  for (int w = 0; w < 4; w += 2) {
    const float radius = sqrt(-2.0f * log(philox_uniform_open0(words[w])));
    const float half_turns = 2.0f * philox_uniform(words[w + 1]);  // angle / pi, exact
    z[w] = radius * cospi(half_turns);
    z[w + 1] = radius * sinpi(half_turns);
  }
  store_block(out, first, n, mean + stddev * (float4)(z[0], z[1], z[2], z[3]));
}

__kernel void uniform_noise(TENSOR(out), const int n, const float lo, const float hi,
                            const ulong seed, const ulong offset) {
  BIND(out);
  uint words[4];
  long first;
  philox_stream_block(seed, offset, words, &first);
  store_block(out, first, n, lo + (hi - lo) * block_uniform(words));
}
