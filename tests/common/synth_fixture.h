// A small procedural dataset for the training tests: written into <dir>/synth on first use.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "data/synth.h"

namespace coamd::test {

inline std::string write_test_synth(const std::filesystem::path& dir, int clips, uint64_t seed, int max_frames = 196,
                                    int min_frames = 40) {
  data::SynthDatasetOptions o;
  o.out = (dir / "synth").string();
  o.clips = clips;
  o.seed = seed;
  o.clip.min_frames = min_frames;
  o.clip.max_frames = max_frames;
  data::write_synth_dataset(o);
  return o.out;
}

}  // namespace coamd::test
