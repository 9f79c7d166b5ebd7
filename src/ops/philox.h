// Philox4x32-10 (Salmon et al., "Parallel random numbers: as easy as 1, 2, 3", SC'11), host side.
// Counter-based: element e of stream `seed` is a pure function of (seed, e), so the device
// (kernels/philox.clh, its twin: keep the two in step) and the host produce bit-identical streams
// and dropout can regenerate its mask in backward instead of storing it.
// Stream layout: element e is word e % 4 of the block at counter (lo(e/4), hi(e/4), 0, 0) under
// key (lo(seed), hi(seed)).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

namespace coamd::ops::philox {

using Block = std::array<uint32_t, 4>;

constexpr uint32_t kMul0 = 0xD2511F53u, kMul1 = 0xCD9E8D57u;    // round multipliers
constexpr uint32_t kWeyl0 = 0x9E3779B9u, kWeyl1 = 0xBB67AE85u;  // key schedule increments

inline Block philox4x32_10(Block ctr, uint32_t k0, uint32_t k1) {
  for (int round = 0; round < 10; ++round) {
    if (round > 0) k0 += kWeyl0, k1 += kWeyl1;
    const uint64_t p0 = static_cast<uint64_t>(kMul0) * ctr[0];
    const uint64_t p1 = static_cast<uint64_t>(kMul1) * ctr[2];
    ctr = {static_cast<uint32_t>(p1 >> 32) ^ ctr[1] ^ k0, static_cast<uint32_t>(p1),
           static_cast<uint32_t>(p0 >> 32) ^ ctr[3] ^ k1, static_cast<uint32_t>(p0)};
  }
  return ctr;
}

// Stream elements 4*group .. 4*group + 3.
inline Block stream_block(uint64_t seed, uint64_t group) {
  return philox4x32_10({static_cast<uint32_t>(group), static_cast<uint32_t>(group >> 32), 0, 0},
                       static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32));
}

inline uint32_t stream_bits(uint64_t seed, uint64_t element) {
  return stream_block(seed, element >> 2)[element & 3];
}

// The top 24 bits as a float in [0, 1): exact in float, hence identical on every device.
inline float uniform(uint32_t bits) { return static_cast<float>(bits >> 8) * 0x1p-24f; }
// The same grid shifted to (0, 1], for logarithms.
inline float uniform_open0(uint32_t bits) { return static_cast<float>((bits >> 8) + 1) * 0x1p-24f; }

// Element e of a standard normal stream on the host, in double: Box-Muller over the pair of
// words e belongs to, the layout of ops::gaussian_noise (whose device arithmetic is float).
inline double normal(uint64_t seed, uint64_t e) {
  constexpr double kPi = 3.14159265358979323846;
  const Block words = stream_block(seed, e >> 2);
  const int pair = static_cast<int>(e & 2);  // the first word of e's Box-Muller pair
  const double radius = std::sqrt(-2.0 * std::log(uniform_open0(words[pair])));
  const double angle = 2.0 * kPi * uniform(words[pair + 1]);
  return radius * ((e & 1) ? std::sin(angle) : std::cos(angle));
}

// The seed of sub-stream `stream` of `seed` (one splitmix64 step), so the draws of one training
// step (masks, dropouts, noise) come from independent streams of a single step seed.
inline uint64_t derive_seed(uint64_t seed, uint64_t stream) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace coamd::ops::philox
