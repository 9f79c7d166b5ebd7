// SplitMix64's finaliser: a bijective 64-bit mix, for deriving independent seeds from
// (seed, index) pairs on the host. Fixed arithmetic, so seeds are the same on every platform.
#pragma once

#include <cstdint>

namespace coamd {

inline uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

}  // namespace coamd
