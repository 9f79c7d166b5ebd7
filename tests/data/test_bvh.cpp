// BVH import: forward kinematics on hand-written files with known answers, channel orders,
// position channels, resampling, malformed files, the joint map, and the real Bandai files
// against the same clips inside bandai2/joints.npy.
#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "data/bvh.h"
#include "data/files.h"
#include "data/npy.h"
#include "io/atomic_file.h"
#include "data_test.h"

namespace coamd::test {
namespace {

std::string bandai_map_path() {
  return (std::filesystem::path(__FILE__).parent_path().parent_path().parent_path() / "data/bandai.map").string();
}

// A root with 6 channels, one child with the given rotation channel order, and an end site.
std::string chain(const std::string& child_channels, const std::string& frames_text, int frames) {
  return "HIERARCHY\nROOT A\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
         "Yrotation\n  JOINT B\n  {\n    OFFSET 0 1 0\n    CHANNELS " +
         child_channels + "\n    End Site\n    {\n      OFFSET 0 1 0\n    }\n  }\n}\nMOTION\nFrames: " +
         std::to_string(frames) + "\nFrame Time: 0.0333333333333\n" + frames_text;
}

Eigen::Matrix3d rot(char axis, double degrees) {
  const Eigen::Vector3d a = axis == 'X' ? Eigen::Vector3d::UnitX() : axis == 'Y' ? Eigen::Vector3d::UnitY()
                                                                                 : Eigen::Vector3d::UnitZ();
  return Eigen::AngleAxisd(degrees * M_PI / 180.0, a).toRotationMatrix();
}

void expect_point(const std::vector<double>& p, int frame, int joints, int j, const Eigen::Vector3d& want) {
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(p[(frame * joints + j) * 3 + c], want[c], 1e-9) << "joint " << j << " axis " << c;
}

TEST(Bvh, ForwardKinematicsOfATwoJointChain) {
  // Root at (1, 2, 3) turned 90 degrees about Z; B turned 90 degrees about X.
  const auto bvh = data::parse_bvh(chain("3 Zrotation Xrotation Yrotation", "1 2 3 90 0 0 0 90 0\n", 1), "chain.bvh");
  ASSERT_EQ(bvh.joints.size(), 3u);
  EXPECT_EQ(bvh.joints[2].name, "B/End Site");
  EXPECT_EQ(bvh.channels, 9);
  const auto p = data::bvh_positions(bvh);
  expect_point(p, 0, 3, 0, {1, 2, 3});
  expect_point(p, 0, 3, 1, {0, 2, 3});  // (1,2,3) + Rz(90) (0,1,0)
  expect_point(p, 0, 3, 2, {0, 2, 4});  // + Rz(90) Rx(90) (0,1,0)
}

TEST(Bvh, RotationChannelsComposeInTheOrderListed) {
  const double z = 30, x = 40, y = 50;
  const Eigen::Vector3d offset(0, 1, 0);
  const std::string values = "0 0 0 10 20 -15 ";
  const Eigen::Matrix3d root = rot('Z', 10) * rot('X', 20) * rot('Y', -15);
  const auto zxy = data::bvh_positions(data::parse_bvh(chain("3 Zrotation Xrotation Yrotation", values + "30 40 50\n", 1), "zxy"));
  const auto xyz = data::bvh_positions(data::parse_bvh(chain("3 Xrotation Yrotation Zrotation", values + "40 50 30\n", 1), "xyz"));
  expect_point(zxy, 0, 3, 1, root * offset);
  expect_point(zxy, 0, 3, 2, root * offset + root * rot('Z', z) * rot('X', x) * rot('Y', y) * offset);
  expect_point(xyz, 0, 3, 2, root * offset + root * rot('X', x) * rot('Y', y) * rot('Z', z) * offset);
  EXPECT_GT(std::abs(zxy[7] - xyz[7]) + std::abs(zxy[6] - xyz[6]), 0.05) << "the orders give different poses";
}

TEST(Bvh, PositionChannelsReplaceTheOffsetOnAnyJoint) {
  const auto bvh = data::parse_bvh(
      chain("6 Xposition Yposition Zposition Yrotation Xrotation Zrotation", "5 0 0 0 0 0 0.5 2 0 0 0 0\n", 1), "pos.bvh");
  const auto p = data::bvh_positions(bvh);
  expect_point(p, 0, 3, 1, {5.5, 2, 0});
  expect_point(p, 0, 3, 2, {5.5, 3, 0});
}

TEST(Bvh, ImportScalesFloorsAndResamplesTo20Fps) {
  // 31 frames at 30 fps, the root moving +1 unit in x per frame and 5 units above the floor.
  std::string frames;
  for (int t = 0; t < 31; ++t) frames += std::to_string(t) + " 5 0 0 0 0 0 0 0\n";
  const auto bvh = data::parse_bvh(chain("3 Zrotation Xrotation Yrotation", frames, 31), "walk.bvh");
  // A map onto a 2-joint "skeleton" is not possible, so map every SMPL joint to A, B or their mid.
  std::string map_text;
  for (int j = 0; j < 22; ++j)
    map_text += data::smpl22().joint_names[j] + " = " + (j % 3 == 0 ? "A" : j % 3 == 1 ? "B" : "mid(A, B)") + "\n";
  const auto map = data::parse_joint_map(map_text, "test.map", data::smpl22());
  data::BvhImportOptions options;
  options.scale = 0.5;
  const auto m = data::import_bvh(bvh, map, data::smpl22(), options);
  ASSERT_EQ(m.frames, 21);  // k = 0 .. floor(30 * 20 / 30)
  ASSERT_EQ(m.joints, 22);
  for (int k = 0; k < 21; ++k) {
    EXPECT_NEAR(m.at(k, 0)[0], 0.5 * 1.5 * k, 1e-5) << k;   // source frame 1.5 k, scaled
    EXPECT_NEAR(m.at(k, 0)[1], 0.0, 1e-6);                 // A is the lowest joint
    EXPECT_NEAR(m.at(k, 1)[1], 0.5, 1e-6);                 // B is 1 unit above A
    EXPECT_NEAR(m.at(k, 2)[1], 0.25, 1e-6);                // the midpoint
  }
  options.floor = false;
  EXPECT_NEAR(data::import_bvh(bvh, map, data::smpl22(), options).at(3, 0)[1], 2.5, 1e-6);
  map_text.replace(map_text.find("= B"), 3, "= C");
  expect_error([&] { data::import_bvh(bvh, data::parse_joint_map(map_text, "m", data::smpl22()), data::smpl22()); },
               Status::invalid_argument, {"'C'", "l_hip"});
}

TEST(Bvh, MalformedFilesNameTheLine) {
  const std::string good = chain("3 Zrotation Xrotation Yrotation", "1 2 3 90 0 0 0 90 0\n", 1);
  struct Case {
    std::string text, fragments[2];
  };
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  const std::vector<Case> cases = {
      {replace("OFFSET 0 1 0\n    CHANNELS", "OFFSET 0 one 0\n    CHANNELS"), {"bad.bvh:8:", "'one'"}},
      {replace("Zrotation Xrotation Yrotation\n    End", "Zrotation Wrotation Yrotation\n    End"),
       {"bad.bvh:9:", "unknown channel 'Wrotation'"}},
      {replace("1 2 3 90 0 0 0 90 0", "1 2 3 90 0 0 0 90"), {"bad.bvh:19:", "8 values, expected 9"}},
      {replace("1 2 3 90 0 0 0 90 0", "1 2 3 90 0 0 0 90 0 7"), {"bad.bvh:19:", "more than 9"}},
      {replace("Frames: 1", "Frames: 2"), {"bad.bvh:", "ends after 1 of 2 frames"}},
      {replace("Frame Time: 0.0333333333333", "Frame Time: 0"), {"bad.bvh:18:", "positive"}},
      {replace("HIERARCHY", "HIERARCHIE"), {"bad.bvh:1:", "expected 'HIERARCHY'"}},
      {replace("  }\n}\nMOTION", "  }\nMOTION"), {"bad.bvh:", "found 'MOTION'"}},
      {replace("    End Site", "    Tail"), {"bad.bvh:10:", "found 'Tail'"}},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.text);
    expect_error([&] { data::parse_bvh(c.text, "bad.bvh"); }, Status::format_error, {c.fragments[0], c.fragments[1]});
  }
  TempDir dir;
  expect_error([&] { data::read_bvh(dir / "none.bvh"); }, Status::io_error, {"none.bvh"});
}

TEST(JointMap, ParsesTheShippedBandaiMapAndRejectsBadMaps) {
  const auto map = data::read_joint_map(bandai_map_path(), data::smpl22());
  EXPECT_EQ(map.sources[0], std::vector<std::string>{"Hips"});
  EXPECT_EQ(map.sources[6], (std::vector<std::string>{"Spine", "Chest"}));
  EXPECT_EQ(map.sources[21], std::vector<std::string>{"Hand_R"});
  const std::string text = io::read_file(bandai_map_path());
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = text;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  const auto& smpl = data::smpl22();
  expect_error([&] { data::parse_joint_map(with("pelvis ", "pelvic "), "m.map", smpl); }, Status::format_error,
               {"m.map:5:", "'pelvic' is not a smpl22 joint"});
  expect_error([&] { data::parse_joint_map(with("r_hip ", "l_hip "), "m.map", smpl); }, Status::format_error,
               {"m.map:7:", "already mapped on line 6"});
  expect_error([&] { data::parse_joint_map(with("head       = Head", ""), "m.map", smpl); }, Status::format_error,
               {"m.map: no mapping for head"});
  expect_error([&] { data::parse_joint_map(with("mid(Spine, Chest)", "mid(Spine)"), "m.map", smpl); },
               Status::format_error, {"m.map:11:", "two rig joints"});
  expect_error([&] { data::parse_joint_map(with("neck       =", "neck"), "m.map", smpl); }, Status::format_error,
               {"m.map:17:", "expected"});
}

// The three sample BVH files converted with the shipped map agree with the same clips in
// bandai2/joints.npy (floored, not canonicalised).
TEST(Bvh, RealFilesMatchTheBandaiDataset) {
  COAMD_REQUIRE_SHARED(joints_path, "data/bandai2/joints.npy");
  COAMD_REQUIRE_SHARED(index_path, "data/bandai2/index.tsv");
  const auto map = data::read_joint_map(bandai_map_path(), data::smpl22());
  data::NpyFile joints(joints_path);
  const auto index = data::split_lines(io::read_file(index_path));
  for (const std::string clip : {"dataset-2_walk_normal_001", "dataset-2_run_normal_001",
                                 "dataset-2_wave-left-hand_normal_001"}) {
    SCOPED_TRACE(clip);
    const std::string bvh_path = shared_file("data/bvh_samples/" + clip + ".bvh");
    ASSERT_FALSE(bvh_path.empty());
    int64_t start = -1, frames = 0;
    for (const auto& line : index) {
      const auto f = data::split(line, '\t');
      if (f[0] == clip) {
        start = std::stoll(f[1]);
        frames = std::stoll(f[2]);
      }
    }
    ASSERT_GE(start, 0);
    const auto m = data::import_bvh(data::read_bvh(bvh_path), map, data::smpl22());
    ASSERT_EQ(m.frames, frames);
    const auto want = joints.read_rows<float>(start, frames);
    double worst = 0.0;
    for (size_t i = 0; i < m.xyz.size(); ++i) worst = std::max(worst, std::abs(double(m.xyz[i]) - want.data[i]));
    std::cout << "[ measure  ] " << clip << ": " << frames << " frames, max |BVH import - bandai2| = " << worst * 1000
              << " mm\n";
    EXPECT_LT(worst, 1e-5);  // the same recipe: only float rounding may differ
  }
}

}  // namespace
}  // namespace coamd::test
