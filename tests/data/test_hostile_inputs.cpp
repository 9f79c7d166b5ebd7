// Inputs that broke a parser, found by the fuzzers (fuzz/) or by reviewing the parsers for them:
// each must be a clear coamd::Error naming the input, never a crash, an overflow or an
// allocation the file does not justify. And the bad-data policy of the dataset loaders.
#include <limits>
#include <sstream>

#include "data/bvh.h"
#include "data/files.h"
#include "data/humanml3d.h"
#include "data/labels.h"
#include "data/npy.h"
#include "data_test.h"
#include "io/atomic_file.h"

namespace coamd::test {
namespace {

std::string npy_with_shape(const std::string& shape) {
  const std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': " + shape + ", }";
  std::string bytes("\x93NUMPY\x01\x00", 8);
  bytes += static_cast<char>(dict.size() & 0xff);
  bytes += static_cast<char>(dict.size() >> 8);
  return bytes + dict;
}

TEST(HostileNpy, AZeroAxisDoesNotHideAnOverflowingRow) {
  // Axis 0 is 0, so the element count is 0, but a row has 2^80 elements (signed overflow before).
  expect_error([] { data::parse_npy_header(npy_with_shape("(0, 1099511627776, 1099511627776)"), "rows.npy"); },
               Status::format_error, {"rows.npy", "shape is too large"});
  const auto header = data::parse_npy_header(npy_with_shape("(0, 22, 3)"), "empty.npy");
  EXPECT_EQ(header.count(), 0);
  EXPECT_EQ(header.row_elements(), 66);
}

TEST(HostileNpy, RowRangesNearTheIntegerLimitAreRefused) {
  TempDir dir;
  const float values[6] = {1, 2, 3, 4, 5, 6};
  data::write_npy(dir / "a.npy", values, {3, 2});
  data::NpyFile file(dir / "a.npy");
  const int64_t huge = std::numeric_limits<int64_t>::max();
  expect_error([&] { file.read_rows<float>(2, huge); }, Status::invalid_argument, {"a.npy", "outside"});
  expect_error([&] { file.read_rows<float>(huge, 1); }, Status::invalid_argument, {"a.npy", "outside"});
  EXPECT_EQ(file.read_rows<float>(3, 0).size(), 0);
}

std::string nested_bvh(int depth) {
  std::string text = "HIERARCHY\nROOT J0\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n";
  for (int d = 1; d < depth; ++d) text += "JOINT J" + std::to_string(d) + "\n{\nOFFSET 0 1 0\n";
  for (int d = 1; d < depth; ++d) text += "}\n";
  return text + "}\nMOTION\nFrames: 1\nFrame Time: 0.05\n0\n";
}

TEST(HostileBvh, DeeplyNestedJointsAreAnErrorNotAStackOverflow) {
  EXPECT_EQ(data::parse_bvh(nested_bvh(200), "deep.bvh").joints.size(), 200u);
  expect_error([] { data::parse_bvh(nested_bvh(1000), "deeper.bvh"); }, Status::format_error,
               {"deeper.bvh:", "nest deeper than 256"});
}

std::string one_joint_bvh(const std::string& frames, const std::string& frame_time, const std::string& rows) {
  return "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0"
         "\nCHANNELS 3 Xposition Yposition Zposition\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\nFrames: " + frames +
         "\nFrame Time: " + frame_time + "\n" + rows;
}

TEST(HostileBvh, ManyJointsTimesManyFramesAreBoundedByTheFileSize) {
  // 20,000 channel-less joints over 50,000 frames of one value each: 10^9 positions (24 GB of
  // forward kinematics) from a file of about 0.5 MB.
  std::string text = "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 1 Xposition\n";
  for (int j = 0; j < 20000; ++j) text += "JOINT j" + std::to_string(j) + "\n{\nOFFSET 0 0 0\n}\n";
  text += "}\nMOTION\nFrames: 50000\nFrame Time: 0.05\n";
  for (int t = 0; t < 50000; ++t) text += "0\n";
  expect_error([&] { data::parse_bvh(text, "wide.bvh"); }, Status::format_error,
               {"wide.bvh:", "more positions than a file of"});
}

TEST(HostileBvh, AFrameCountTheFileDoesNotHoldIsAnError) {
  // 10^8 frames announced, one present: the values are not reserved up front any more.
  expect_error([] { data::parse_bvh(one_joint_bvh("100000000", "0.05", "1 2 3\n"), "frames.bvh"); },
               Status::format_error, {"frames.bvh", "ends after 1 of 100000000 frames"});
}

data::JointMap map_every_joint_to(const std::string& rig_joint) {
  data::JointMap map;
  map.sources.assign(data::smpl22().num_joints(), {rig_joint});
  return map;
}

TEST(HostileBvh, AnImportThatWouldResampleToAbsurdLengthsIsAnError) {
  // Frame Time 1e300 s: the frame count overflowed an int (undefined behaviour) before.
  const auto bvh = data::parse_bvh(one_joint_bvh("2", "1e300", "0 0 0\n1 1 1\n"), "slow.bvh");
  expect_error([&] { data::import_bvh(bvh, map_every_joint_to("Hips"), data::smpl22()); }, Status::format_error,
               {"resample to", "at most 16 times as many"});
  // Found by fuzz_bvh running slowly: 2 frames of 1000 s made a 264 MB motion of 400,001 frames.
  const auto long_frames = data::parse_bvh(one_joint_bvh("2", "1000", "0 0 0\n1 1 1\n"), "long.bvh");
  expect_error([&] { data::import_bvh(long_frames, map_every_joint_to("Hips"), data::smpl22()); },
               Status::format_error, {"resample to 20001 frames"});
  // 16 times is allowed: 0.8 s frames to 20 fps.
  const auto slow = data::parse_bvh(one_joint_bvh("2", "0.8", "0 0 0\n1 1 1\n"), "slow.bvh");
  EXPECT_EQ(data::import_bvh(slow, map_every_joint_to("Hips"), data::smpl22()).frames, 17);
}

TEST(HostileBvh, PositionsThatOverflowAreAnError) {
  // Finite in the file, but the midpoint's sum of two joints at 1e308 is not.
  const auto bvh = data::parse_bvh(one_joint_bvh("1", "0.05", "1e308 1e308 0\n"), "far.bvh");
  data::JointMap map = map_every_joint_to("Hips");
  map.sources[1] = {"Hips", "Hips/End Site"};
  expect_error([&] { data::import_bvh(bvh, map, data::smpl22()); }, Status::format_error, {"overflow"});
  // Found by fuzz_bvh: a position of 9e64 is a finite double but no float (the cast was
  // undefined, and the motion held infinities).
  const auto huge = data::parse_bvh(one_joint_bvh("2", "0.05", "0 9.18e64 0\n0 1 0\n"), "huge.bvh");
  expect_error([&] { data::import_bvh(huge, map_every_joint_to("Hips"), data::smpl22()); }, Status::format_error,
               {"overflow a float"});
}

TEST(HostileCaptions, LinesThatAreNotUtf8AreSkippedWithTheirLine) {
  EXPECT_EQ(data::invalid_utf8_at("plain ascii"), std::string::npos);
  EXPECT_EQ(data::invalid_utf8_at("caf\xC3\xA9 \xE2\x82\xAC \xF0\x9F\x98\x80"), std::string::npos);
  EXPECT_EQ(data::invalid_utf8_at("a\xC0\x80"), 1u);          // overlong NUL
  EXPECT_EQ(data::invalid_utf8_at("ab\xED\xA0\x80"), 2u);     // a UTF-16 surrogate
  EXPECT_EQ(data::invalid_utf8_at("\xF4\x90\x80\x80"), 0u);   // above U+10FFFF
  EXPECT_EQ(data::invalid_utf8_at("x\xE2\x82"), 1u);          // truncated
  EXPECT_EQ(data::invalid_utf8_at("\x8A"), 0u);               // a lone continuation byte
  std::vector<std::string> skipped;
  const auto captions = data::parse_captions(
      "a person walks#a/DET person/NOUN walk/VERB#0.0#0.0\n"
      "a person \x8A walks#a/DET person/NOUN\x8A walk/VERB#0.0#0.0\n" +
          std::string(100000, 'w') + "#w/VERB#0#0\n",
      "t.txt", skipped);
  ASSERT_EQ(captions.size(), 2u);  // the valid line and the very long one
  EXPECT_EQ(captions[1].caption.text.size(), 100000u);
  ASSERT_EQ(skipped.size(), 1u);
  EXPECT_NE(skipped[0].find("t.txt:2: not UTF-8"), std::string::npos) << skipped[0];
}

TEST(HostileLabels, ALabelFileThatCannotBeWrittenAsJsonIsAnError) {
  // A clip id that is not UTF-8 made nlohmann::json throw out of action_labels_json (found by
  // fuzz_labels through a caption word; captions are now checked, ids still reach the writer).
  data::ActionLabelSet set;
  set.clips.push_back({"clip\xFF", {}, {}, {}});
  expect_error([&] { data::action_labels_json(set, {}); }, Status::format_error, {"label file"});
}

// A three-clip dataset whose second clip has a corrupt NPY header.
std::string dataset_with_a_corrupt_clip(const TempDir& dir) {
  const std::string root = dir / "d";
  const data::Motion motion{60, 22, std::vector<float>(60 * 22 * 3, 0.25f)};
  for (const char* id : {"a", "b", "c"}) {
    data::write_humanml3d_clip(root, id, motion, {{"a person walks", {"a/DET", "person/NOUN", "walk/VERB"}}});
    data::add_to_split(root, "train", id);
  }
  io::write_file_atomic(root + "/new_joints/b.npy", "\x93NUMPX not a header");
  return root;
}

class BadDataPolicy : public ::testing::Test {
 protected:
  void TearDown() override { data::set_bad_data_policy({}); }
};

TEST_F(BadDataPolicy, AnUnreadableClipIsSkippedWithAWarningNamingItsFile) {
  TempDir dir;
  const std::string root = dataset_with_a_corrupt_clip(dir);
  std::ostringstream warnings;
  data::set_bad_data_policy({false, &warnings});
  const auto set = data::load_humanml3d(root);
  EXPECT_EQ(set.clips.size(), 2u);
  ASSERT_EQ(set.report.skipped.size(), 1u);
  const std::string w = warnings.str();
  EXPECT_NE(w.find("warning: split 'train' of '" + root + "': 1 unreadable item(s) (of 3 ids)"), std::string::npos) << w;
  EXPECT_NE(w.find(root + "/new_joints/b.npy"), std::string::npos) << w;
  EXPECT_NE(w.find("bad magic"), std::string::npos) << w;
}

TEST_F(BadDataPolicy, StrictMakesAnUnreadableClipAnError) {
  TempDir dir;
  const std::string root = dataset_with_a_corrupt_clip(dir);
  data::set_bad_data_policy({true, nullptr});
  expect_error([&] { data::load_humanml3d(root); }, Status::format_error,
               {"--strict", root + "/new_joints/b.npy", "bad magic"});
  // A clean dataset loads under --strict too.
  io::write_file_atomic(root + "/train.txt", "a\nc\n");
  EXPECT_EQ(data::load_humanml3d(root).clips.size(), 2u);
}

}  // namespace
}  // namespace coamd::test
