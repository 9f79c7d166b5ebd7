// `coamd synth` output: the HumanML3D layout loads with the dataset loader, splits partition the
// ids, labels.json holds every clip, and the bytes depend on the seed only (not the thread count).
#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include "../data/data_test.h"
#include "data/humanml3d.h"
#include "data/labels.h"
#include "data/synth.h"
#include "io/atomic_file.h"

namespace coamd::data {
namespace {

SynthDatasetOptions options_for(const std::string& dir, uint64_t seed, int threads) {
  SynthDatasetOptions o;
  o.out = dir;
  o.clips = 40;
  o.seed = seed;
  o.threads = threads;
  return o;
}

TEST(SynthDataset, LoadsWithTheHumanML3DLoader) {
  test::TempDir dir;
  const SynthStats stats = write_synth_dataset(options_for(dir.path(), 4, 2));
  EXPECT_EQ(stats.clips, 40);
  std::set<std::string> seen;
  int listed = 0;
  for (const char* split : {"train", "val", "test"}) {
    for (const auto& id : read_split(dir.path(), split)) {
      EXPECT_TRUE(seen.insert(id).second) << id << " is in two splits";
      ++listed;
    }
  }
  EXPECT_EQ(listed, 40);
  EXPECT_EQ(read_split(dir.path(), "train").size(), 32u);
  EXPECT_EQ(read_split(dir.path(), "val").size(), 2u);
  EXPECT_EQ(read_split(dir.path(), "test").size(), 6u);

  HumanML3DOptions load;
  load.split = "all";
  const Dataset data = load_humanml3d(dir.path(), load);
  EXPECT_TRUE(data.report.skipped.empty()) << data.report.skipped.front();
  EXPECT_EQ(data.report.filtered_by_length, 0);
  ASSERT_EQ(data.clips.size(), 40u);
  ASSERT_EQ(data.entries.size(), 40u);
  int64_t frames = 0;
  for (const auto& e : data.entries) {
    EXPECT_EQ(e.captions.size(), 3u) << e.name;
    EXPECT_EQ(e.start, 0);
    frames += e.frames;
  }
  EXPECT_EQ(frames, stats.frames);
  const SynthClip clip7 = synthesize_clip(4, 7);
  EXPECT_EQ(data.clips[7].xyz, clip7.motion.xyz);

  const auto labels = read_synth_labels(dir / "labels.json");
  ASSERT_EQ(labels.size(), 40u);
  for (const auto& [id, list] : labels) EXPECT_FALSE(list.empty()) << id;
  std::vector<std::string> skipped;
  const auto captions = read_dataset_captions(dir.path(), skipped);
  EXPECT_TRUE(skipped.empty());
  ASSERT_EQ(captions.size(), 40u);
  EXPECT_EQ(captions[0].id, "000000");
  EXPECT_EQ(captions[0].lines.size(), 3u);
}

TEST(SynthDataset, BytesDependOnTheSeedNotTheThreads) {
  test::TempDir a, b, c;
  write_synth_dataset(options_for(a.path(), 9, 1));
  write_synth_dataset(options_for(b.path(), 9, 3));
  write_synth_dataset(options_for(c.path(), 10, 2));
  int differ = 0;
  for (const char* file : {"new_joints/000003.npy", "texts/000003.txt", "new_joints/000039.npy", "texts/000021.txt",
                           "train.txt", "labels.json"}) {
    EXPECT_EQ(io::read_file(a / file), io::read_file(b / file)) << file;
    differ += io::read_file(a / file) != io::read_file(c / file);
  }
  EXPECT_EQ(differ, 6) << "another seed gives other files";
}

TEST(SynthDataset, BadOptionsAreErrors) {
  test::TempDir dir;
  SynthDatasetOptions o = options_for(dir.path(), 0, 1);
  o.clips = 0;
  test::expect_error([&] { write_synth_dataset(o); }, Status::invalid_argument, {"--clips"});
  o.clips = 2;
  o.clip.min_frames = 10;
  test::expect_error([&] { write_synth_dataset(o); }, Status::invalid_argument, {"min_frames"});
}

}  // namespace
}  // namespace coamd::data
