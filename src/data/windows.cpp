#include "data/windows.h"

#include <algorithm>

namespace coamd::data {

WindowSampler::WindowSampler(const Dataset& dataset, const NormStats& stats, int window)
    : window_(window), dims_(stats.dims()) {
  clips_.reserve(dataset.clips.size());
  for (const Motion& m : dataset.clips) {
    std::vector<float> x = m.xyz;
    normalize(stats, x.data(), m.frames);
    clips_.push_back(std::move(x));
  }
  for (const Entry& e : dataset.entries) {
    if (e.frames < window) continue;
    entries_.push_back(&e);
    total_ += e.frames - window + 1;
    cumulative_.push_back(total_);
  }
}

void WindowSampler::sample(std::mt19937_64& rng, int batch, std::vector<float>& out) const {
  out.resize(size_t(batch) * window_ * dims_);
  std::uniform_int_distribution<int64_t> pick(0, total_ - 1);
  for (int b = 0; b < batch; ++b) {
    const int64_t k = pick(rng);
    const size_t e = std::upper_bound(cumulative_.begin(), cumulative_.end(), k) - cumulative_.begin();
    const int64_t before = e == 0 ? 0 : cumulative_[e - 1];
    const int start = entries_[e]->start + static_cast<int>(k - before);
    const std::vector<float>& clip = clips_[entries_[e]->clip];
    std::copy_n(clip.begin() + int64_t(start) * dims_, size_t(window_) * dims_,
                out.begin() + int64_t(b) * window_ * dims_);
  }
}

}  // namespace coamd::data
