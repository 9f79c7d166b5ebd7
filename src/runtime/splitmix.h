// SplitMix64's finaliser: a bijective 64-bit mix, for deriving independent seeds from
// (seed, index) pairs on the host. Fixed arithmetic, so seeds are the same on every platform.
#pragma once

#include <cstdint>
#include <string>

namespace coamd {

inline uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// FNV-1a (64 bit) of a byte string: stable hashes of names and file contents.
inline uint64_t fnv1a(const std::string& bytes) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (const unsigned char c : bytes) h = (h ^ c) * 0x100000001b3ull;
  return h;
}

}  // namespace coamd
