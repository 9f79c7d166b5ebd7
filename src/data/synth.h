// `coamd synth`: a procedural text-motion dataset in the HumanML3D layout:
//   new_joints/<id>.npy (T, 22, 3) float32, texts/<id>.txt (3 captions, HumanML3D text format),
//   train.txt / val.txt / test.txt (80 / 5 / 15 %), all.txt, labels.json (id -> ground-truth
//   action labels). Every file is written atomically; the output depends only on the seed and the
//   options, never on the thread count.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "data/animator.h"

namespace coamd::data {

struct SynthDatasetOptions {
  std::string out;      // output directory (created)
  int clips = 1000;
  uint64_t seed = 0;
  SynthOptions clip;    // frame range
  int threads = 0;      // 0: 4 per hardware thread, at least 8 (the writes wait on fsync)
};

struct SynthStats {
  int clips = 0;
  int64_t frames = 0;
  double seconds = 0;   // wall time of the whole write
};

SynthStats write_synth_dataset(const SynthDatasetOptions& options);

// labels.json of a synthetic dataset: id -> ground-truth action labels (format_error when it is
// not an object of string lists).
std::map<std::string, std::vector<std::string>> read_synth_labels(const std::string& path);

// The id of clip `index`: six digits, zero-padded ("000042").
std::string synth_clip_id(int index);

// The seed of clip `index`'s captions (a stream apart from its motion's).
uint64_t caption_seed(uint64_t seed, uint64_t index);

}  // namespace coamd::data
