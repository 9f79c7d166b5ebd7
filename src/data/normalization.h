// Per-dimension normalisation statistics of the flattened motion (model-spec §1.3): for joints
// positions [T, J*3], mean and std of each of the J*3 dimensions over every frame of a training
// split, x_norm = (x - mean) / std. A std floor keeps near-constant dimensions finite.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "data/dataset.h"
#include "data/motion.h"

namespace coamd::data {

struct NormStats {
  std::vector<float> mean, std;  // each [dims]
  int64_t frames = 0;            // frames the statistics were computed over
  float std_floor = 0.0f;
  int dims() const { return static_cast<int>(mean.size()); }
};

constexpr float kDefaultStdFloor = 1e-3f;  // metres: 1 mm

// Statistics over every frame of the clips (summed in double); std = max(population std, floor).
// Status::invalid_argument when the clips are empty or their joint counts differ.
NormStats compute_stats(const std::vector<const Motion*>& clips, float std_floor = kDefaultStdFloor);

// Statistics over every frame of each clip of the dataset, each clip counted once (sub-clip
// entries share their clip's frames).
NormStats dataset_stats(const Dataset& data, float std_floor = kDefaultStdFloor);

// x[n, dims] in place; valid for any number of rows.
void normalize(const NormStats& stats, float* x, int64_t rows);
void denormalize(const NormStats& stats, float* x, int64_t rows);

// The statistics as one JSON object {"dims", "frames", "std_floor", "mean": [...], "std": [...]}
// (the .json files below and checkpoints' "normalization" metadata); indent < 0: one line.
std::string stats_to_json(const NormStats& stats, int indent = -1);
// Parses and checks that object; Status::format_error starting with `source` (the file, and what
// in it) when it is malformed or invalid.
NormStats stats_from_json(const std::string& json, const std::string& source);

// A path ending in ".json" holds {"dims", "frames", "std_floor", "mean": [...], "std": [...]};
// any other path is a .npy of shape (2, dims): row 0 mean, row 1 std. Writes are atomic.
void save_stats(const std::string& path, const NormStats& stats);
NormStats load_stats(const std::string& path);

}  // namespace coamd::data
