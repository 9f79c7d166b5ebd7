// Reading a motion for the output commands: .npy of (T, 22, 3), a .bvh coamd wrote (no map), a
// .bvh with a map; wrong shapes, extensions, NaN and foreign joint names give clear errors.
#include <cmath>
#include <filesystem>

#include "data/animator.h"
#include "data/motion_file.h"
#include "data/npy.h"
#include "data_test.h"

namespace coamd::test {
namespace {

TEST(MotionFile, ReadsNpyAndOwnBvh) {
  TempDir dir;
  const auto& s = data::smpl22();
  const auto motion = data::synthesize_clip(5, 4).motion;
  data::write_npy(dir / "m.npy", motion.xyz.data(), {motion.frames, 22, 3});
  const auto npy = data::read_motion_file(dir / "m.npy", s);
  EXPECT_EQ(npy.frames, motion.frames);
  EXPECT_EQ(npy.xyz, motion.xyz);
  data::write_bvh(dir / "m.bvh", data::motion_to_bvh(motion, s));
  const auto bvh = data::read_motion_file(dir / "m.bvh", s);
  ASSERT_EQ(bvh.frames, motion.frames);
  double worst = 0;
  for (size_t i = 0; i < motion.xyz.size(); ++i) worst = std::max(worst, std::abs(double(bvh.xyz[i]) - motion.xyz[i]));
  EXPECT_LT(worst, 1e-3) << "a coamd BVH keeps its heights (no flooring) and round-trips";
}

TEST(MotionFile, BadFilesNameTheProblem) {
  TempDir dir;
  const auto& s = data::smpl22();
  auto motion = data::synthesize_clip(5, 4).motion;
  data::write_npy(dir / "flat.npy", motion.xyz.data(), {motion.frames, 66});
  expect_error([&] { data::read_motion_file(dir / "flat.npy", s); }, Status::invalid_argument,
               {"flat.npy", "(T, 22, 3)"});
  data::write_npy(dir / "zero.npy", motion.xyz.data(), {0, 22, 3});
  expect_error([&] { data::read_motion_file(dir / "zero.npy", s); }, Status::invalid_argument, {"no frames"});
  motion.at(3, 7)[1] = NAN;
  data::write_npy(dir / "nan.npy", motion.xyz.data(), {motion.frames, 22, 3});
  expect_error([&] { data::read_motion_file(dir / "nan.npy", s); }, Status::numeric_error, {"frame 3", "l_ankle"});
  expect_error([&] { data::read_motion_file(dir / "m.txt", s); }, Status::invalid_argument, {".npy or .bvh"});
  expect_error([&] { data::read_motion_file(dir / "absent.npy", s); }, Status::io_error, {"absent.npy"});
  auto bvh = data::motion_to_bvh(data::synthesize_clip(5, 4).motion, s);
  bvh.joints[0].name = "Hips";
  data::write_bvh(dir / "rig.bvh", bvh);
  expect_error([&] { data::read_motion_file(dir / "rig.bvh", s); }, Status::invalid_argument,
               {"rig.bvh", "joint map"});
}

}  // namespace
}  // namespace coamd::test
