// BVH export: a motion written by motion_to_bvh re-imports (without a joint map) to the same
// positions within 1 mm, on a procedural clip and on the real HumanML3D sample; the rotations are
// pure swings below single-child joints; bad motions are refused and nothing is written.
#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <random>

#include "data/animator.h"
#include "data/bvh.h"
#include "data/npy.h"
#include "data_test.h"

namespace coamd::test {
namespace {

// Largest joint distance (metres) between a motion and its export re-imported like
// `coamd import-bvh` without --map (own joint map, no flooring, centimetres).
double round_trip_error(const data::Motion& motion, const std::string& dir, bool stretch = false) {
  const auto& skeleton = data::smpl22();
  const std::string path = dir + "/motion.bvh";
  data::BvhExportOptions export_options;
  export_options.stretch = stretch;
  data::write_bvh(path, data::motion_to_bvh(motion, skeleton, export_options));
  const auto bvh = data::read_bvh(path);
  const auto map = data::own_joint_map(bvh, skeleton);
  EXPECT_EQ(map.sources.size(), 22u) << "the exported joint names are not recognised";
  data::BvhImportOptions options;
  options.floor = false;
  const auto back = data::import_bvh(bvh, map, skeleton, options);
  EXPECT_EQ(back.frames, motion.frames);
  EXPECT_EQ(back.joints, motion.joints);
  if (back.frames != motion.frames || back.joints != motion.joints) return INFINITY;
  double worst = 0;
  for (int t = 0; t < motion.frames; ++t)
    for (int j = 0; j < motion.joints; ++j) {
      double d2 = 0;
      for (int c = 0; c < 3; ++c) d2 += std::pow(double(back.at(t, j)[c]) - motion.at(t, j)[c], 2);
      worst = std::max(worst, std::sqrt(d2));
    }
  return worst;
}

TEST(BvhExport, ProceduralClipsRoundTripWithin1mm) {
  TempDir dir;
  const auto seeded = static_cast<uint64_t>(::testing::UnitTest::GetInstance()->random_seed());
  for (uint64_t index : {uint64_t{0}, uint64_t{7}, uint64_t{23}, 100 + seeded}) {
    const auto clip = data::synthesize_clip(5, index);
    const double worst = round_trip_error(clip.motion, dir.path());
    std::cout << "[ measure  ] synth clip " << index << " (" << clip.motion.frames
              << " frames): max |import(export) - motion| = " << worst * 1000 << " mm\n";
    EXPECT_LT(worst, 1e-3) << "clip " << index;
  }
}

TEST(BvhExport, HumanML3DSampleRoundTripsWithin1mm) {
  COAMD_REQUIRE_SHARED(path, "data/humanml3d_sample/new_joints/000000.npy");
  const auto array = data::read_npy<float>(path);
  ASSERT_EQ(array.shape.size(), 3u);
  const data::Motion motion{static_cast<int>(array.shape[0]), static_cast<int>(array.shape[1]), array.data};
  TempDir dir;
  const double worst = round_trip_error(motion, dir.path());
  std::cout << "[ measure  ] humanml3d_sample 000000 (" << motion.frames
            << " frames): max |import(export) - motion| = " << worst * 1000 << " mm\n";
  EXPECT_LT(worst, 1e-3);
}

// Bone lengths that vary over the clip (as in generated or resampled motions): up to 1 cm of
// noise on every joint. The rigid rig cannot follow them; with stretch the round trip is exact.
TEST(BvhExport, StretchReproducesVaryingBoneLengths) {
  auto motion = data::synthesize_clip(5, 9).motion;
  std::mt19937 rng(::testing::UnitTest::GetInstance()->random_seed());
  std::uniform_real_distribution<float> noise(-0.01f, 0.01f);
  for (auto& v : motion.xyz) v += noise(rng);
  TempDir dir;
  const double rigid = round_trip_error(motion, dir.path()), stretched = round_trip_error(motion, dir.path(), true);
  std::cout << "[ measure  ] 1 cm joint noise: rigid rig " << rigid * 1000 << " mm, stretch " << stretched * 1000
            << " mm\n";
  EXPECT_GT(rigid, 5e-3);
  EXPECT_LT(stretched, 1e-5);
}

TEST(BvhExport, HierarchyHasMeanBoneLengthsAndATPose) {
  const auto clip = data::synthesize_clip(5, 3);
  const auto& s = data::smpl22();
  const auto bvh = data::motion_to_bvh(clip.motion, s);
  ASSERT_EQ(bvh.frames, clip.motion.frames);
  EXPECT_DOUBLE_EQ(bvh.frame_time, 0.05);
  EXPECT_EQ(bvh.joints[0].name, "pelvis");
  EXPECT_EQ(bvh.joints[0].channels.size(), 6u);
  EXPECT_EQ(bvh.channels, 6 + 21 * 3);
  // The left elbow's bone points along +X in the rest pose, with the clip's mean forearm length.
  const int elbow = bvh.joint("l_wrist");
  ASSERT_GE(elbow, 0);
  double mean = 0;
  for (int t = 0; t < clip.motion.frames; ++t) {
    const float *a = clip.motion.at(t, s.joint("l_elbow")), *b = clip.motion.at(t, s.joint("l_wrist"));
    mean += std::sqrt(std::pow(a[0] - b[0], 2) + std::pow(a[1] - b[1], 2) + std::pow(a[2] - b[2], 2));
  }
  mean /= clip.motion.frames;
  EXPECT_NEAR(bvh.joints[elbow].offset[0], 100 * mean, 1e-6);
  EXPECT_NEAR(bvh.joints[elbow].offset[1], 0.0, 1e-12);
  EXPECT_NEAR(bvh.joints[elbow].offset[2], 0.0, 1e-12);
  // Single-child joints turn without twist: the local rotation's axis is perpendicular to the
  // rest bone, so rotating the rest bone's perpendicular plane keeps the knee's axis off the bone.
  const int knee = bvh.joint("l_knee");
  const auto& ch = bvh.joints[knee];
  for (int t = 0; t < bvh.frames; t += 10) {
    const double* v = bvh.values.data() + static_cast<size_t>(t) * bvh.channels + ch.first_channel;
    const auto r = (Eigen::AngleAxisd(v[0] * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                    Eigen::AngleAxisd(v[1] * M_PI / 180, Eigen::Vector3d::UnitX()) *
                    Eigen::AngleAxisd(v[2] * M_PI / 180, Eigen::Vector3d::UnitY()));
    const Eigen::AngleAxisd aa(r);
    if (aa.angle() > 1e-6) EXPECT_NEAR(aa.axis().dot(Eigen::Vector3d::UnitY()), 0.0, 1e-6) << "frame " << t;
  }
}

TEST(BvhExport, OwnJointMapOnlyForCoamdNames) {
  const auto clip = data::synthesize_clip(5, 1);
  auto bvh = data::motion_to_bvh(clip.motion, data::smpl22());
  EXPECT_EQ(data::own_joint_map(bvh, data::smpl22()).sources.size(), 22u);
  bvh.joints[3].name = "Spine";
  EXPECT_TRUE(data::own_joint_map(bvh, data::smpl22()).sources.empty());
}

TEST(BvhExport, BadMotionsAreRefusedAndNothingIsWritten) {
  TempDir dir;
  const auto& s = data::smpl22();
  const std::string out = dir / "out.bvh";
  auto clip = data::synthesize_clip(5, 2).motion;
  auto export_to = [&](const data::Motion& m, const std::string& path) {
    data::write_bvh(path, data::motion_to_bvh(m, s));
  };
  data::Motion nan = clip;
  nan.at(4, 5)[1] = NAN;
  expect_error([&] { export_to(nan, out); }, Status::numeric_error, {"frame 4", "r_knee"});
  data::Motion wrong{clip.frames, 21, std::vector<float>(static_cast<size_t>(clip.frames) * 21 * 3)};
  expect_error([&] { export_to(wrong, out); }, Status::invalid_argument, {"21 joints"});
  data::Motion empty{0, 22, {}};
  expect_error([&] { export_to(empty, out); }, Status::invalid_argument, {"no frames"});
  expect_error([&] { export_to(clip, dir / "missing/out.bvh"); }, Status::io_error, {"missing/out.bvh"});
  expect_error([&] { data::motion_to_bvh(clip, data::kit21()); }, Status::invalid_argument, {"smpl22"});
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

}  // namespace
}  // namespace coamd::test
