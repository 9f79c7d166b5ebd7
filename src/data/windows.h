// Fixed-length training windows: every length-`window` window (stride 1) of every entry of a
// dataset, normalised, drawn uniformly (the autoencoder's batches; data/batching.h has the
// variable-length, captioned batches).
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "data/dataset.h"
#include "data/normalization.h"

namespace coamd::data {

class WindowSampler {
 public:
  // Entries shorter than `window` are left out; windows() is 0 when none is long enough.
  WindowSampler(const Dataset& dataset, const NormStats& stats, int window);
  int64_t windows() const { return total_; }

  // out [batch, window, dims]: `batch` windows drawn uniformly with replacement from `rng`.
  void sample(std::mt19937_64& rng, int batch, std::vector<float>& out) const;

 private:
  int window_, dims_;
  std::vector<std::vector<float>> clips_;  // normalised, aligned with the dataset's clips
  std::vector<const Entry*> entries_;      // those with at least `window` frames
  std::vector<int64_t> cumulative_;        // windows of entries_[0..e]
  int64_t total_ = 0;
};

}  // namespace coamd::data
