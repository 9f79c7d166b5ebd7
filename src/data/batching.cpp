#include "data/batching.h"

#include <algorithm>
#include <random>

#include "runtime/error.h"
#include "runtime/splitmix.h"

namespace coamd::data {
namespace {

// Uniform in [0, n) by rejection: unbiased and the same on every platform (mt19937_64 is).
uint64_t uniform(std::mt19937_64& rng, uint64_t n) {
  const uint64_t limit = std::mt19937_64::max() - std::mt19937_64::max() % n;
  for (;;) {
    const uint64_t r = rng();
    if (r < limit) return r % n;
  }
}

// Distinct streams: epoch orders and per-sample draws never share a seed.
std::mt19937_64 generator(uint64_t seed, uint64_t purpose, uint64_t index) {
  return std::mt19937_64(splitmix64(splitmix64(seed ^ splitmix64(purpose)) ^ index));
}

}  // namespace

BatchSampler::BatchSampler(const Dataset& data, const BatchOptions& options) : data_(&data), options_(options) {
  require(!data.entries.empty() && data.skeleton != nullptr, "BatchSampler: the dataset has no entries");
  require(options.batch_size >= 1, "BatchSampler: batch_size must be at least 1");
  require(options.unit >= 1 && options.window >= options.unit && options.window % options.unit == 0,
          "BatchSampler: window " + std::to_string(options.window) + " must be a positive multiple of unit " +
              std::to_string(options.unit));
  require(!options.stats || options.stats->dims() == data.skeleton->dims(),
          "BatchSampler: the normalisation statistics have " +
              std::to_string(options.stats ? options.stats->dims() : 0) + " dims, the skeleton " +
              std::to_string(data.skeleton->dims()));
}

const std::vector<int>& BatchSampler::order(int64_t epoch) const {
  if (epoch != cached_epoch_) {
    const size_t n = data_->entries.size();
    cached_order_.resize(n);
    for (size_t i = 0; i < n; ++i) cached_order_[i] = static_cast<int>(i);
    auto rng = generator(options_.seed, 1, static_cast<uint64_t>(epoch));
    for (size_t i = n - 1; i > 0; --i) std::swap(cached_order_[i], cached_order_[uniform(rng, i + 1)]);
    cached_epoch_ = epoch;
  }
  return cached_order_;
}

Batch BatchSampler::next() { return batch_at(next_++); }

Batch BatchSampler::batch_at(int64_t k) const {
  const int B = options_.batch_size, T = options_.window, J = data_->skeleton->num_joints();
  const int64_t n = static_cast<int64_t>(data_->entries.size());
  Batch batch;
  batch.index = k;
  batch.batch = B;
  batch.frames = T;
  batch.joints = J;
  batch.motion.assign(static_cast<size_t>(B) * T * J * 3, 0.0f);
  for (int b = 0; b < B; ++b) {
    const int64_t p = k * B + b;  // position in the endless sequence of samples
    const int e = order(p / n)[p % n];
    const Entry& entry = data_->entries[e];
    auto rng = generator(options_.seed, 2, static_cast<uint64_t>(p));
    int length = std::min(entry.frames, T);
    if (length >= options_.unit) length -= length % options_.unit;
    const int start = static_cast<int>(uniform(rng, static_cast<uint64_t>(entry.frames - length + 1)));
    const Motion& clip = data_->clips[entry.clip];
    float* row = batch.motion.data() + static_cast<size_t>(b) * T * J * 3;
    std::copy_n(clip.at(entry.start + start, 0), static_cast<size_t>(length) * J * 3, row);
    if (options_.stats) normalize(*options_.stats, row, length);
    batch.lengths.push_back(length);
    batch.entries.push_back(e);
    batch.starts.push_back(start);
    batch.captions.push_back(entry.captions.empty() ? std::string()
                                                    : entry.captions[uniform(rng, entry.captions.size())].text);
  }
  return batch;
}

Prefetcher::Prefetcher(BatchSampler sampler, int depth)
    : sampler_(std::move(sampler)), depth_(static_cast<size_t>(std::max(1, depth))), thread_([this] { run(); }) {}

Prefetcher::~Prefetcher() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  space_.notify_all();
  thread_.join();
}

void Prefetcher::run() {
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      space_.wait(lock, [this] { return stop_ || queue_.size() < depth_; });
      if (stop_) return;
    }
    try {
      Batch batch = sampler_.next();  // built outside the lock: the consumer never waits on it
      std::lock_guard<std::mutex> lock(mutex_);
      queue_.push_back(std::move(batch));
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      error_ = std::current_exception();
      ready_.notify_all();
      return;
    }
    ready_.notify_one();
  }
}

Batch Prefetcher::next() {
  std::unique_lock<std::mutex> lock(mutex_);
  ready_.wait(lock, [this] { return !queue_.empty() || error_; });
  if (queue_.empty()) std::rethrow_exception(error_);
  Batch batch = std::move(queue_.front());
  queue_.pop_front();
  lock.unlock();
  space_.notify_one();
  return batch;
}

}  // namespace coamd::data
