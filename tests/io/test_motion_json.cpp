// The motion JSON: joints (rounded to 0.01 mm), skeleton and settings survive a parse; bad
// motions are refused and nothing is written.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "data/animator.h"
#include "io/atomic_file.h"
#include "io/motion_json.h"
#include "../data/data_test.h"

namespace coamd::test {
namespace {

TEST(MotionJson, ParsesBackToTheMotionAndTheSettings) {
  const auto motion = data::synthesize_clip(3, ::testing::UnitTest::GetInstance()->random_seed()).motion;
  TempDir dir;
  const nlohmann::json settings = {{"prompt", "a person walks"}, {"seed", 7}, {"cfg", 4.5}};
  io::write_motion_json(dir / "m.json", motion, data::smpl22(), settings);
  const auto j = nlohmann::json::parse(io::read_file(dir / "m.json"));
  EXPECT_EQ(j["format"], "coamd-motion");
  EXPECT_EQ(j["skeleton"], "smpl22");
  EXPECT_EQ(j["fps"], 20.0);
  EXPECT_EQ(j["frames"], motion.frames);
  EXPECT_EQ(j["joint_names"][4], "l_knee");
  EXPECT_EQ(j["parents"][4], 1);
  EXPECT_EQ(j["settings"], settings);
  ASSERT_EQ(j["joints"].size(), static_cast<size_t>(motion.frames));
  double worst = 0;
  for (int t = 0; t < motion.frames; ++t) {
    ASSERT_EQ(j["joints"][t].size(), 22u);
    for (int k = 0; k < 22; ++k)
      for (int c = 0; c < 3; ++c)
        worst = std::max(worst, std::abs(j["joints"][t][k][c].get<double>() - motion.at(t, k)[c]));
  }
  EXPECT_LE(worst, 0.5e-5 + 1e-9);
}

TEST(MotionJson, BadMotionsAreRefusedAndNothingIsWritten) {
  TempDir dir;
  auto motion = data::synthesize_clip(3, 1).motion;
  expect_error([&] { io::write_motion_json(dir / "m.json", motion, data::smpl22(), nlohmann::json::array()); },
               Status::invalid_argument, {"settings"});
  expect_error([&] { io::write_motion_json(dir / "m.json", motion, data::kit21()); }, Status::invalid_argument,
               {"kit21"});
  motion.at(1, 21)[2] = INFINITY;
  expect_error([&] { io::write_motion_json(dir / "m.json", motion, data::smpl22()); }, Status::numeric_error,
               {"frame 1", "r_wrist"});
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

}  // namespace
}  // namespace coamd::test
