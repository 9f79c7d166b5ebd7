// Dropout and noise from the Philox stream. One work-item per Philox block (four elements).
// dropout_backward is this same kernel applied to the gradient: the same (seed, offset)
// regenerates the same mask, so no mask is stored.
#include "philox.clh"

__kernel void dropout_forward(TENSOR(out), TENSOR(in), const int n, const float p,
                              const float scale, const ulong seed, const ulong offset) {
  BIND(out); BIND(in);
  uint words[4];
  long first;
  philox_stream_block(seed, offset, words, &first);
  if (first >= 0 && first + 4 <= n) {  // the common case: a whole block, as vector loads/stores
    const float4 x = vload4(0, in + first);
    const float4 u = (float4)(philox_uniform(words[0]), philox_uniform(words[1]),
                              philox_uniform(words[2]), philox_uniform(words[3]));
    vstore4(select((float4)(0.0f), x * scale, u >= p), 0, out + first);
    return;
  }
  for (int w = 0; w < 4; ++w) {
    const long i = first + w;
    if (i >= 0 && i < n) out[i] = philox_uniform(words[w]) >= p ? in[i] * scale : 0.0f;
  }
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
  for (int w = 0; w < 4; ++w) {
    const long i = first + w;
    if (i >= 0 && i < n) out[i] = mean + stddev * z[w];
  }
}

__kernel void uniform_noise(TENSOR(out), const int n, const float lo, const float hi,
                            const ulong seed, const ulong offset) {
  BIND(out);
  uint words[4];
  long first;
  philox_stream_block(seed, offset, words, &first);
  for (int w = 0; w < 4; ++w) {
    const long i = first + w;
    if (i >= 0 && i < n) out[i] = lo + (hi - lo) * philox_uniform(words[w]);
  }
}
