// Normalisation statistics: values, the std floor, the round trip through JSON and .npy.
#include <cmath>
#include <fstream>
#include <random>

#include "data/normalization.h"
#include "data_test.h"

namespace coamd::test {
namespace {

TEST(Normalization, ComputesPerDimensionMeanAndStdWithAFloor) {
  const uint64_t seed = std::random_device{}();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> value(0.5f, 2.0f);
  std::vector<data::Motion> clips;
  for (const int frames : {1, 17, 64}) {
    data::Motion m{frames, 22, std::vector<float>(static_cast<size_t>(frames) * 66)};
    for (auto& v : m.xyz) v = value(rng);
    for (int t = 0; t < frames; ++t) m.at(t, 5)[1] = 0.75f;  // a constant dimension
    clips.push_back(std::move(m));
  }
  const auto stats = data::compute_stats({&clips[0], &clips[1], &clips[2]});
  ASSERT_EQ(stats.dims(), 66);
  EXPECT_EQ(stats.frames, 82);
  for (int d = 0; d < 66; ++d) {
    double sum = 0, sq = 0;
    for (const auto& c : clips)
      for (int t = 0; t < c.frames; ++t) sum += c.xyz[t * 66 + d];
    const double mean = sum / 82;
    for (const auto& c : clips)
      for (int t = 0; t < c.frames; ++t) sq += (c.xyz[t * 66 + d] - mean) * (c.xyz[t * 66 + d] - mean);
    EXPECT_NEAR(stats.mean[d], mean, 1e-5);
    EXPECT_NEAR(stats.std[d], std::max(std::sqrt(sq / 82), 1e-3), 1e-5);
  }
  EXPECT_EQ(stats.std[5 * 3 + 1], data::kDefaultStdFloor);
  // normalize then denormalize is the identity up to rounding.
  auto x = clips[1].xyz;
  data::normalize(stats, x.data(), 17);
  double mean0 = 0;
  for (int t = 0; t < 17; ++t) mean0 += x[t * 66];
  EXPECT_LT(std::abs(mean0 / 17), 2.0);
  data::denormalize(stats, x.data(), 17);
  for (size_t i = 0; i < x.size(); ++i) EXPECT_NEAR(x[i], clips[1].xyz[i], 1e-5f);
  expect_error([] { data::compute_stats(std::vector<const data::Motion*>{}); }, Status::invalid_argument,
               {"no clips"});

  // Over a dataset, a clip shared by several entries counts once.
  data::Dataset d;
  d.skeleton = &data::smpl22();
  d.clips = {clips[1], clips[2]};
  d.entries = {{"a", 0, 0, 17, {}}, {"a@2", 0, 3, 10, {}}, {"b", 1, 0, 64, {}}};
  const auto over = data::dataset_stats(d);
  const auto direct = data::compute_stats({&clips[1], &clips[2]});
  EXPECT_EQ(over.frames, 81);
  EXPECT_EQ(over.mean, direct.mean);
  EXPECT_EQ(over.std, direct.std);
}

TEST(Normalization, SavesAndLoadsJsonAndNpy) {
  TempDir dir;
  data::NormStats stats;
  for (int d = 0; d < 66; ++d) {
    stats.mean.push_back(0.01f * d - 0.3f);
    stats.std.push_back(0.5f + 0.001f * d);
  }
  stats.frames = 1234;
  stats.std_floor = 1e-3f;
  for (const std::string name : {"stats.json", "stats.npy"}) {
    data::save_stats(dir / name, stats);
    const auto back = data::load_stats(dir / name);
    EXPECT_EQ(back.mean, stats.mean) << name;
    EXPECT_EQ(back.std, stats.std) << name;
  }
  EXPECT_EQ(data::load_stats(dir / "stats.json").frames, 1234);
  std::ofstream(dir / "bad.json") << "{\"mean\": [1, 2], \"std\": [1]}";
  expect_error([&] { data::load_stats(dir / "bad.json"); }, Status::format_error, {"bad.json", "one length"});
  std::ofstream(dir / "zero.json") << "{\"mean\": [1], \"std\": [0]}";
  expect_error([&] { data::load_stats(dir / "zero.json"); }, Status::format_error, {"zero.json", "dimension 0"});
  std::ofstream(dir / "garbage.json") << "{mean";
  expect_error([&] { data::load_stats(dir / "garbage.json"); }, Status::format_error, {"garbage.json"});
  expect_error([&] { data::load_stats(dir / "missing.json"); }, Status::io_error, {"missing.json"});
}

}  // namespace
}  // namespace coamd::test
