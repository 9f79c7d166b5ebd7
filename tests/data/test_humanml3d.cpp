// HumanML3D / KIT-ML loader: the real sample, and datasets written by the test that exercise the
// length filter, timed sub-clips, and every kind of malformed entry.
#include <filesystem>
#include <fstream>

#include "data/humanml3d.h"
#include "data/npy.h"
#include "data_test.h"

namespace coamd::test {
namespace {

bool mentions(const std::vector<std::string>& reasons, const std::string& a, const std::string& b) {
  for (const auto& r : reasons)
    if (r.find(a) != std::string::npos && r.find(b) != std::string::npos) return true;
  return false;
}

void write_clip(const std::string& dir, const std::string& id, int frames, int joints) {
  data::Motion m{frames, joints, std::vector<float>(static_cast<size_t>(frames) * joints * 3)};
  for (size_t i = 0; i < m.xyz.size(); ++i) m.xyz[i] = static_cast<float>(i % 1000) * 1e-3f;
  data::write_humanml3d_clip(dir, id, m, {});
}

TEST(HumanML3D, LoadsTheRealSample) {
  COAMD_REQUIRE_SHARED(sample, "data/humanml3d_sample");
  TempDir dir;
  std::filesystem::copy(sample, dir.path(), std::filesystem::copy_options::recursive);
  std::ofstream(dir / "train.txt") << "000000\n";
  const auto data = data::load_humanml3d(dir.path());
  ASSERT_EQ(data.clips.size(), 1u);
  EXPECT_TRUE(data.report.skipped.empty());
  ASSERT_EQ(data.entries.size(), 1u);
  const auto& e = data.entries[0];
  EXPECT_EQ(e.name, "000000");
  EXPECT_EQ(e.frames, 116);
  ASSERT_EQ(e.captions.size(), 4u);
  EXPECT_EQ(e.captions[0].text, "a man kicks something or someone with his left leg.");
  EXPECT_EQ(e.captions[0].tokens.front(), "a/DET");
  EXPECT_EQ(e.captions[0].tokens.back(), "leg/NOUN");
  EXPECT_EQ(e.captions[3].text, "he is flying kick with his left leg");
}

TEST(HumanML3D, FollowsTheReferenceFilterAndSubClipRules) {
  TempDir dir;
  write_clip(dir.path(), "long", 100, 22);
  write_clip(dir.path(), "short", 39, 22);   // below 40: dropped with its captions
  write_clip(dir.path(), "edge", 199, 22);   // the longest kept
  write_clip(dir.path(), "toolong", 200, 22);
  write_clip(dir.path(), "timedonly", 120, 22);
  write_clip(dir.path(), "kitshape", 50, 21);
  std::filesystem::create_directories(dir / "texts");
  std::ofstream(dir / "texts/long.txt") << "walks forward.#walk/VERB forward/ADV#0.0#0.0\n"
                                        << "\n"
                                        << "waves.#wave/VERB#1.0#3.5\n"          // frames [20, 70)
                                        << "too short part#x/X#0.5#1.0\n"        // 10 frames
                                        << "clamped tail#x/X#3#20\n"             // [60, 100) = 40
                                        << "missing field#x/X#0.0\n"
                                        << "bad number#x/X#zero#0.0\n"
                                        << "#x/X#0.0#0.0\n"
                                        << "negative#x/X#-1#2\n"
                                        << "nan means whole#x/X#nan#nan\n";
  std::ofstream(dir / "texts/short.txt") << "a#a/X#0.0#0.0\n";
  std::ofstream(dir / "texts/edge.txt") << "edge#e/X#0.0#0.0\r\n";
  std::ofstream(dir / "texts/toolong.txt") << "t#t/X#0.0#0.0\n";
  std::ofstream(dir / "texts/timedonly.txt") << "part#p/X#0.5#3.0\n";
  std::ofstream(dir / "texts/kitshape.txt") << "k#k/X#0.0#0.0\n";
  std::ofstream(dir / "train.txt") << "long\nshort\n\nedge\ntoolong\ntimedonly\nmissing\nkitshape\nnotext\n";
  write_clip(dir.path(), "notext", 60, 22);

  const auto data = data::load_humanml3d(dir.path());
  EXPECT_EQ(data.report.ids, 8);
  std::vector<std::string> names;
  for (const auto& e : data.entries) names.push_back(e.name);
  EXPECT_EQ(names, (std::vector<std::string>{"long", "long@3", "long@5", "edge", "timedonly@1"}));
  EXPECT_EQ(data.clip_ids, (std::vector<std::string>{"long", "edge", "timedonly"}));
  ASSERT_EQ(data.entries.size(), 5u);
  EXPECT_EQ(data.entries[0].captions.size(), 2u);  // the whole-clip line and the NaN line
  EXPECT_EQ(data.entries[0].captions[1].text, "nan means whole");
  EXPECT_EQ(data.entries[1].start, 20);
  EXPECT_EQ(data.entries[1].frames, 50);
  EXPECT_EQ(data.entries[2].start, 60);
  EXPECT_EQ(data.entries[2].frames, 40);
  EXPECT_EQ(data.entries[3].frames, 199);
  EXPECT_EQ(data.entries[3].captions[0].text, "edge");
  EXPECT_EQ(data.entries[4].start, 10);
  EXPECT_EQ(data.entries[4].frames, 50);
  EXPECT_EQ(data.clips[data.entries[4].clip].frames, 120);
  EXPECT_EQ(data.report.filtered_by_length, 3);  // short, toolong, "too short part"
  const auto& why = data.report.skipped;
  EXPECT_EQ(why.size(), 7u);
  EXPECT_TRUE(mentions(why, "long.txt:6:", "4 '#'-separated fields, found 3"));
  EXPECT_TRUE(mentions(why, "long.txt:7:", "not non-negative numbers"));
  EXPECT_TRUE(mentions(why, "long.txt:8:", "empty caption"));
  EXPECT_TRUE(mentions(why, "long.txt:9:", "not non-negative"));
  EXPECT_TRUE(mentions(why, "missing.npy", "cannot open"));
  EXPECT_TRUE(mentions(why, "kitshape.npy", "(T, 22, 3)"));
  EXPECT_TRUE(mentions(why, "notext.txt", "cannot open"));

  // The same files as KIT-ML: 21 joints, 24 <= T < 200.
  std::ofstream(dir / "kit.txt") << "kitshape\nlong\n";
  data::HumanML3DOptions kit;
  kit.skeleton = &data::kit21();
  kit.split = "kit";
  const auto k = data::load_humanml3d(dir.path(), kit);
  ASSERT_EQ(k.entries.size(), 1u);
  EXPECT_EQ(k.entries[0].name, "kitshape");
  EXPECT_EQ(k.clips[0].joints, 21);
  EXPECT_TRUE(mentions(k.report.skipped, "long.npy", "(T, 21, 3)"));

  expect_error([&] { data::load_humanml3d(dir.path(), {&data::smpl22(), "val"}); }, Status::io_error,
               {"val.txt"});
}

TEST(HumanML3D, WritesClipsItReadsBack) {
  TempDir dir;
  data::Motion m{45, 22, std::vector<float>(45 * 66)};
  for (size_t i = 0; i < m.xyz.size(); ++i) m.xyz[i] = 0.001f * static_cast<float>(i);
  data::write_humanml3d_clip(dir.path(), "clip", m, {{"a person jumps.", {"a/DET", "person/NOUN", "jump/VERB"}}});
  std::ofstream(dir / "all.txt") << "clip\n";
  const auto data = data::load_humanml3d(dir.path(), {&data::smpl22(), "all"});
  ASSERT_EQ(data.entries.size(), 1u);
  EXPECT_EQ(data.clips[0].xyz, m.xyz);
  EXPECT_EQ(data.entries[0].captions[0].text, "a person jumps.");
  EXPECT_EQ(data.entries[0].captions[0].tokens.size(), 3u);
  expect_error([&] { data::write_humanml3d_clip(dir.path(), "x", m, {{"a # b", {}}}); },
               Status::invalid_argument, {"'#'"});
  data::add_to_split(dir.path(), "all", "clip");
  data::add_to_split(dir.path(), "all", "other");
  data::add_to_split(dir.path(), "new", "clip");
  EXPECT_EQ(data::read_split(dir.path(), "all"), (std::vector<std::string>{"clip", "other"}));
  EXPECT_EQ(data::read_split(dir.path(), "new"), std::vector<std::string>{"clip"});
}

TEST(HumanML3D, DescribesWhatWasLeftOut) {
  data::LoadReport report;
  report.ids = 5;
  report.filtered_by_length = 2;
  report.skipped = {"a.txt:1: x", "b.npy: y", "c.txt:3: z"};
  const std::string text = data::describe(report, 2);
  EXPECT_NE(text.find("5 ids, 2 clips"), std::string::npos) << text;
  EXPECT_NE(text.find("3 malformed"), std::string::npos) << text;
  EXPECT_NE(text.find("b.npy: y"), std::string::npos) << text;
  EXPECT_EQ(text.find("c.txt"), std::string::npos) << text;
  EXPECT_NE(text.find("1 more"), std::string::npos) << text;
}

}  // namespace
}  // namespace coamd::test
