// Batching: crops, padding, caption draws, epoch coverage, determinism, and the prefetch thread.
#include <map>
#include <random>
#include <set>

#include "data/batching.h"
#include "data_test.h"

namespace coamd::test {
namespace {

// Entries of assorted lengths over clips with distinct values, two sharing a clip.
data::Dataset make_dataset(uint64_t seed) {
  std::mt19937_64 rng(seed);
  data::Dataset d;
  d.skeleton = &data::smpl22();
  const std::vector<int> lengths = {3, 40, 57, 196, 199, 250, 120};
  for (size_t c = 0; c < lengths.size(); ++c) {
    data::Motion m{lengths[c], 22, std::vector<float>(static_cast<size_t>(lengths[c]) * 66)};
    for (auto& v : m.xyz) v = static_cast<float>(rng() % 10000) * 1e-4f;
    d.clip_ids.push_back("clip" + std::to_string(c));
    d.clips.push_back(std::move(m));
    d.entries.push_back({d.clip_ids.back(), static_cast<int>(c), 0, lengths[c],
                         {{"caption a of " + std::to_string(c), {}}, {"caption b of " + std::to_string(c), {}}}});
  }
  d.entries.push_back({"clip5@2", 5, 30, 100, {{"the sub-clip", {}}}});
  return d;
}

data::BatchOptions options_of(int batch_size, int window, uint64_t seed) {
  data::BatchOptions options;
  options.batch_size = batch_size;
  options.window = window;
  options.seed = seed;
  return options;
}

TEST(Batching, CropsPadsAndDrawsCaptionsFromTheEntry) {
  const uint64_t seed = std::random_device{}();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const auto d = make_dataset(seed);
  data::NormStats stats;
  stats.mean.assign(66, 0.25f);
  stats.std.assign(66, 0.5f);
  for (const bool normalise : {false, true}) {
    auto options = options_of(5, 64, seed);
    options.stats = normalise ? &stats : nullptr;
    data::BatchSampler sampler(d, options);
    std::map<int, int> drawn;
    for (int k = 0; k < 16; ++k) {  // 80 samples = 10 epochs of 8 entries
      const auto batch = sampler.next();
      ASSERT_EQ(batch.motion.size(), 5u * 64 * 66);
      for (int b = 0; b < 5; ++b) {
        const auto& entry = d.entries[batch.entries[b]];
        const int len = batch.lengths[b];
        ++drawn[batch.entries[b]];
        EXPECT_EQ(len, entry.frames < 4 ? entry.frames : std::min(entry.frames, 64) / 4 * 4);
        EXPECT_GE(batch.starts[b], 0);
        EXPECT_LE(batch.starts[b] + len, entry.frames);
        const auto& clip = d.clips[entry.clip];
        for (int t = 0; t < 64; ++t)
          for (int i = 0; i < 66; ++i) {
            const float got = batch.motion[(static_cast<size_t>(b) * 64 + t) * 66 + i];
            if (t >= len) {
              ASSERT_EQ(got, 0.0f);
              continue;
            }
            const float x = clip.xyz[static_cast<size_t>(entry.start + batch.starts[b] + t) * 66 + i];
            ASSERT_EQ(got, normalise ? (x - 0.25f) / 0.5f : x);
          }
        bool known = false;
        for (const auto& c : entry.captions) known |= c.text == batch.captions[b];
        EXPECT_TRUE(known) << batch.captions[b];
      }
    }
    for (int e = 0; e < 8; ++e) EXPECT_EQ(drawn[e], 10) << "each epoch visits every entry once";
  }
}

TEST(Batching, IsDeterministicBySeed) {
  const auto d = make_dataset(7);
  auto options = options_of(3, 196, 42);
  data::BatchSampler a(d, options), b(d, options);
  options.seed = 43;
  data::BatchSampler c(d, options);
  bool differs = false;
  for (int k = 0; k < 12; ++k) {
    const auto x = a.next(), y = b.next(), z = c.next();
    EXPECT_EQ(x.motion, y.motion);
    EXPECT_EQ(x.captions, y.captions);
    EXPECT_EQ(x.starts, y.starts);
    EXPECT_EQ(a.batch_at(k).motion, x.motion);
    differs |= x.entries != z.entries || x.starts != z.starts || x.captions != z.captions;
  }
  EXPECT_TRUE(differs);
}

TEST(Batching, PrefetcherYieldsTheSamplersSequence) {
  const auto d = make_dataset(11);
  const auto options = options_of(4, 128, 5);
  data::BatchSampler reference(d, options);
  {
    data::Prefetcher prefetch(data::BatchSampler(d, options), 3);
    for (int k = 0; k < 20; ++k) {
      const auto got = prefetch.next();
      const auto want = reference.next();
      EXPECT_EQ(got.index, k);
      EXPECT_EQ(got.motion, want.motion);
      EXPECT_EQ(got.captions, want.captions);
    }
  }
  // Destroying a prefetcher whose queue is full must not hang.
  data::Prefetcher idle(data::BatchSampler(d, options), 2);
}

TEST(Batching, RejectsBadOptions) {
  const auto d = make_dataset(1);
  data::BatchOptions options;
  options.window = 30;
  expect_error([&] { data::BatchSampler(d, options); }, Status::invalid_argument, {"window 30"});
  options.window = 32;
  options.batch_size = 0;
  expect_error([&] { data::BatchSampler(d, options); }, Status::invalid_argument, {"batch_size"});
  options.batch_size = 2;
  data::NormStats stats;
  stats.mean.assign(63, 0.0f);
  stats.std.assign(63, 1.0f);
  options.stats = &stats;
  expect_error([&] { data::BatchSampler(d, options); }, Status::invalid_argument, {"63 dims"});
  data::Dataset empty;
  empty.skeleton = &data::smpl22();
  expect_error([&] { data::BatchSampler(empty, {}); }, Status::invalid_argument, {"no entries"});
}

}  // namespace
}  // namespace coamd::test
