// Training batches from a Dataset: entries in a fresh random order every epoch, a random crop of
// each to at most `window` frames (lengths rounded down to a multiple of `unit`), one caption drawn
// per sample, optional normalisation, zero padding. Deterministic: batch k depends only on the
// dataset, the options and the seed (crops and captions of sample p draw from a generator seeded
// with (seed, p)), on every platform (no std:: distributions, whose output is
// implementation-defined). Prefetcher builds batches on a background thread ahead of use.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "data/dataset.h"
#include "data/normalization.h"

namespace coamd::data {

struct BatchOptions {
  int batch_size = 32;
  int window = 196;                  // frames per row; a multiple of unit
  int unit = 4;                      // the autoencoder's down-sampling factor
  uint64_t seed = 0;
  const NormStats* stats = nullptr;  // when set, valid frames are normalised (padding stays 0)
};

struct Batch {
  int64_t index = 0;  // k: the k-th batch of the sampler
  int batch = 0, frames = 0, joints = 0;
  std::vector<float> motion;          // [batch, frames, joints*3], zero beyond lengths[b]
  std::vector<int> lengths;           // valid frames per row
  std::vector<int> entries;           // the Dataset entry of each row
  std::vector<int> starts;            // first frame of the crop within the entry
  std::vector<std::string> captions;  // the caption drawn for each row ("" if the entry has none)
};

class BatchSampler {
 public:
  // The dataset must outlive the sampler. Status::invalid_argument for an empty dataset or bad
  // options (window not a positive multiple of unit, batch_size < 1, stats of another size).
  BatchSampler(const Dataset& data, const BatchOptions& options);
  Batch next();
  // The k-th batch, without changing the sampler's position (next() returns batch_at(k++)).
  Batch batch_at(int64_t k) const;

 private:
  const std::vector<int>& order(int64_t epoch) const;

  const Dataset* data_;
  BatchOptions options_;
  int64_t next_ = 0;
  mutable int64_t cached_epoch_ = -1;
  mutable std::vector<int> cached_order_;
};

class Prefetcher {
 public:
  // Starts a thread that keeps up to `depth` batches of the sampler ready.
  Prefetcher(BatchSampler sampler, int depth = 2);
  ~Prefetcher();
  Prefetcher(const Prefetcher&) = delete;
  Prefetcher& operator=(const Prefetcher&) = delete;
  // The next batch in order (the same as the sampler's next()); rethrows an error of the thread.
  Batch next();

 private:
  void run();

  BatchSampler sampler_;
  const size_t depth_;
  std::mutex mutex_;
  std::condition_variable ready_, space_;
  std::deque<Batch> queue_;
  std::exception_ptr error_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace coamd::data
