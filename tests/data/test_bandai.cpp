// Bandai loader: index parsing, the stratified and leave-styles-out splits, templated captions,
// and loading clips from the shared joints.npy.
#include <fstream>
#include <map>
#include <set>

#include "data/bandai.h"
#include "data/canonicalize.h"
#include "data_test.h"

namespace coamd::test {
namespace {

TEST(Bandai, ReadsTheIndexAndSplitsItStratifiedAndDeterministically) {
  COAMD_REQUIRE_SHARED(index_path, "data/bandai2/index.tsv");
  const auto clips = data::read_bandai_index(index_path);
  ASSERT_EQ(clips.size(), 2902u);
  EXPECT_EQ(clips[0].id, "dataset-2_raise-up-both-hands_active_001");
  EXPECT_EQ(data::bandai_contents()[clips[0].content], "raise-up-both-hands");
  EXPECT_EQ(data::bandai_styles()[clips[0].style], "active");
  EXPECT_EQ(clips[1].start, 25);
  EXPECT_EQ(clips[1].frames, 30);

  const auto train = data::bandai_split(clips, "train"), val = data::bandai_split(clips, "val"),
             test = data::bandai_split(clips, "test");
  EXPECT_EQ(train.size() + val.size() + test.size(), clips.size());
  std::set<int> all(train.begin(), train.end());
  all.insert(val.begin(), val.end());
  all.insert(test.begin(), test.end());
  EXPECT_EQ(all.size(), clips.size()) << "the splits are disjoint and cover the index";
  EXPECT_NEAR(static_cast<double>(val.size()) / clips.size(), 0.1, 0.02);
  // Every content x style group appears in every split.
  std::map<std::pair<int, int>, std::set<std::string>> seen;
  for (const auto& [name, rows] : {std::pair{"train", train}, {"val", val}, {"test", test}})
    for (const int r : rows) seen[{clips[r].content, clips[r].style}].insert(name);
  EXPECT_EQ(seen.size(), 70u);
  for (const auto& group : seen) EXPECT_EQ(group.second.size(), 3u);
  // Deterministic and independent of the order of the index.
  auto reversed = clips;
  std::reverse(reversed.begin(), reversed.end());
  std::set<std::string> a, b;
  for (const int r : test) a.insert(clips[r].id);
  for (const int r : data::bandai_split(reversed, "test")) b.insert(reversed[r].id);
  EXPECT_EQ(a, b);

  const auto lso_train = data::bandai_split(clips, "train", {"elderly", "youthful"});
  const auto lso_test = data::bandai_split(clips, "test", {"elderly", "youthful"});
  for (const int r : lso_train) EXPECT_TRUE(clips[r].style != 1 && clips[r].style != 6);
  for (const int r : lso_test) EXPECT_TRUE(clips[r].style == 1 || clips[r].style == 6);
  EXPECT_GT(lso_test.size(), 500u);
  expect_error([&] { data::bandai_split(clips, "dev"); }, Status::invalid_argument, {"'dev'"});
  expect_error([&] { data::bandai_split(clips, "train", {"sleepy"}); }, Status::invalid_argument, {"'sleepy'"});
}

TEST(Bandai, RejectsMalformedIndexRows) {
  TempDir dir;
  const std::string header = "clip_id\tstart_frame\tnum_frames\tcontent\tsource\tsrc_fps\tsrc_frames\tstyle\ttake\ttpose_dropped\n";
  std::ofstream(dir / "a.tsv") << header << "c1\t0\t25\twalk\ts\t30\t38\tnormal\t001\t0\n"
                               << "c2\t25\t30\tjump\ts\t30\t45\tnormal\t002\t0\n";
  expect_error([&] { data::read_bandai_index(dir / "a.tsv"); }, Status::format_error, {"a.tsv:3:", "'jump'"});
  std::ofstream(dir / "b.tsv") << header << "c1\t0\tx\twalk\ts\t30\t38\tnormal\t001\t0\n";
  expect_error([&] { data::read_bandai_index(dir / "b.tsv"); }, Status::format_error, {"b.tsv:2:", "num_frames"});
  std::ofstream(dir / "c.tsv") << header << "c1\t0\t25\twalk\n";
  expect_error([&] { data::read_bandai_index(dir / "c.tsv"); }, Status::format_error, {"c.tsv:2:", "found 4"});
  std::ofstream(dir / "d.tsv") << "clip_id\tstart\n";
  expect_error([&] { data::read_bandai_index(dir / "d.tsv"); }, Status::format_error, {"d.tsv:1:", "start_frame"});
}

TEST(Bandai, TemplatedCaptionsNameTheActionSideAndStyle) {
  for (int c = 0; c < 10; ++c)
    for (int s = 0; s < 7; ++s) {
      const auto captions = data::bandai_captions(c, s);
      ASSERT_GE(captions.size(), 4u);
      const std::string& content = data::bandai_contents()[c];
      for (const auto& caption : captions) {
        const bool left = caption.text.find("left") != std::string::npos;
        const bool right = caption.text.find("right") != std::string::npos;
        EXPECT_EQ(left, content.find("left") != std::string::npos) << caption.text;
        EXPECT_EQ(right, content.find("right") != std::string::npos) << caption.text;
      }
      // Mirroring a left caption gives a caption of the right action.
      if (content.find("left") != std::string::npos) {
        const auto mirrored = data::bandai_captions(c + 1, s);
        EXPECT_EQ(data::mirror_caption(captions[0].text), mirrored[0].text);
      }
    }
  EXPECT_EQ(data::bandai_captions(0, 5)[0].text, "a person walks forward.");
  EXPECT_EQ(data::bandai_captions(3, 1)[1].text, "someone runs forward like an elderly person.");
  expect_error([] { data::bandai_captions(10, 0); }, Status::invalid_argument, {"bandai_captions"});
}

TEST(Bandai, LoadsCanonicalClipsOfASplit) {
  COAMD_REQUIRE_SHARED(dir, "data/bandai2");
  const auto bandai = data::load_bandai(dir, {"test", {}, true});
  ASSERT_GT(bandai.data.clips.size(), 200u);
  ASSERT_EQ(bandai.labels.size(), bandai.data.clips.size());
  ASSERT_EQ(bandai.data.entries.size(), bandai.data.clips.size());
  for (size_t i = 0; i < bandai.data.clips.size(); i += 25) {
    const auto& m = bandai.data.clips[i];
    EXPECT_EQ(m.frames, bandai.labels[i].frames);
    EXPECT_NEAR(m.at(0, 0)[0], 0.0f, 1e-5f);
    EXPECT_NEAR(m.at(0, 0)[2], 0.0f, 1e-5f);
    const auto f = data::facing_xz(m, 0, data::smpl22());
    EXPECT_NEAR(f[1], 1.0, 1e-5);
    EXPECT_FALSE(bandai.data.entries[i].captions.empty());
  }
  const auto raw = data::load_bandai(dir, {"test", {}, false});
  EXPECT_EQ(raw.data.clip_ids, bandai.data.clip_ids);
  EXPECT_NE(raw.data.clips[0].xyz, bandai.data.clips[0].xyz);
}

}  // namespace
}  // namespace coamd::test
