// Kinematic statistics (eval/kinematics.h) against values computed by hand on constructed clips.
#include <gtest/gtest.h>

#include <cmath>

#include "data/motion.h"
#include "eval/kinematics.h"
#include "runtime/error.h"
#include "constructed_clips.h"

namespace coamd::eval {
namespace {

using test::standing;
using test::two_feet;
using test::kFps;

constexpr double kPi = 3.14159265358979323846;

TEST(Kinematics, DerivativesOfACubicPath) {
  // x = c t^3 for every joint: third differences are 6 c h^3 (jerk 6 c), second differences
  // 6 c t h^2 at the middle frame (acceleration 6 c t).
  const double c = 0.5;
  data::Motion m = standing(12);
  for (int t = 0; t < m.frames; ++t)
    for (int j = 0; j < 22; ++j) m.at(t, j)[0] += static_cast<float>(c * std::pow(t / kFps, 3));
  const auto speed = joint_derivative(m, 3, 1, kFps), accel = joint_derivative(m, 3, 2, kFps),
             jerk = joint_derivative(m, 3, 3, kFps);
  ASSERT_EQ(speed.size(), 11u);
  ASSERT_EQ(accel.size(), 10u);
  ASSERT_EQ(jerk.size(), 9u);
  for (int t = 0; t < 11; ++t)
    EXPECT_NEAR(speed[t], c * (std::pow((t + 1) / kFps, 3) - std::pow(t / kFps, 3)) * kFps, 1e-4);
  for (int t = 0; t < 10; ++t) EXPECT_NEAR(accel[t], 6 * c * (t + 1) / kFps, 2e-3) << t;
  for (double v : jerk) EXPECT_NEAR(v, 6 * c, 0.05);
  const ClipKinematics k = clip_kinematics(m, kFps);
  EXPECT_NEAR(percentile(k.jerk[0], 95), 3.0, 0.05);
  EXPECT_NEAR(percentile(k.accel[0], 50), 6 * c * 5.5 / kFps, 2e-3);
  EXPECT_EQ(k.spike_frames, 0);
  EXPECT_EQ(k.spike_candidates, 12 - 3);
  EXPECT_EQ(joint_derivative(m, 0, 3, kFps).size(), 9u);
  EXPECT_TRUE(joint_derivative(standing(3), 0, 3, kFps).empty());
}

TEST(Kinematics, MeanJointSpeedAveragesTheJoints) {
  // The pelvis moves 10 cm a frame along x, the left wrist 5 cm along z from frame 2 on; the other
  // 20 joints stand still.
  data::Motion m = standing(6);
  for (int t = 0; t < m.frames; ++t) {
    m.at(t, 0)[0] += 0.1f * t;
    m.at(t, 20)[2] += 0.05f * std::max(0, t - 2);
  }
  const ClipKinematics k = clip_kinematics(m, kFps);
  ASSERT_EQ(k.mean_joint_speed.size(), 5u);
  for (int t = 0; t < 5; ++t)
    EXPECT_NEAR(k.mean_joint_speed[t], (0.1 + (t >= 2 ? 0.05 : 0.0)) * kFps / 22, 1e-5) << t;
  EXPECT_TRUE(clip_kinematics(standing(1), kFps).mean_joint_speed.empty());
}

TEST(Kinematics, ContactsStepsCadenceClearanceAndSkating) {
  const data::Motion m = two_feet();
  const ClipKinematics k = clip_kinematics(m, kFps);
  // The last planted frame before a swing moves on the next step, so it is not a contact.
  for (int t = 0; t < 40; ++t) {
    const bool left = t < 9 || (t >= 15 && t < 29) || t >= 35;
    const bool right = t < 19 || t >= 25;
    EXPECT_EQ(k.contact[t][0], left) << t;
    EXPECT_EQ(k.contact[t][1], right) << t;
  }
  // Strikes: left 15, right 25, left 35; steps between the ankles at those frames.
  ASSERT_EQ(k.step_lengths.size(), 2u);
  EXPECT_NEAR(k.step_lengths[0], std::hypot(0.2, 0.4), 1e-6);
  EXPECT_NEAR(k.step_lengths[1], std::hypot(0.2, 0.4), 1e-6);  // right at frame 25, left at 35
  EXPECT_NEAR(k.cadence, 2 * 60.0 * kFps / (35 - 15), 1e-9);
  ASSERT_EQ(k.clearances.size(), 3u);  // left, left, right (per foot, in time order)
  EXPECT_NEAR(k.clearances[0], 0.25, 1e-6);
  EXPECT_NEAR(k.clearances[1], 0.20, 1e-6);
  EXPECT_NEAR(k.clearances[2], 0.30, 1e-6);
  // Skating: the right foot's toe and ankle each slide 0.4 m/s over 5 steps; nothing else moves
  // while low.
  int sliding = 0;
  for (double v : k.skate_speeds) {
    if (v > kSkateSpeed) {
      ++sliding;
      EXPECT_NEAR(v, 0.4, 1e-5);
    } else {
      EXPECT_NEAR(v, 0.0, 1e-6);
    }
  }
  EXPECT_EQ(sliding, 10);
  EXPECT_EQ(k.penetrating_frames, 0);
  EXPECT_EQ(k.floating_frames, 0);
}

TEST(Kinematics, KneeFlexionAtEachStrike) {
  data::Motion m = two_feet();
  // At the strikes (left 15, right 25, left 35) the striking leg's knee is straight, bent 90
  // degrees and bent 60: hip -> knee and knee -> ankle at those angles, 0.4 m each.
  auto leg = [&](int t, int f, double bend) {
    const float* ankle = m.at(t, kFootAnkle[f]);
    const double knee[3] = {ankle[0], ankle[1] + 0.4 * std::cos(bend), ankle[2] + 0.4 * std::sin(bend)};
    for (int x = 0; x < 3; ++x) {
      m.at(t, kLegKnee[f])[x] = static_cast<float>(knee[x]);
      m.at(t, kLegHip[f])[x] = static_cast<float>(knee[x] + (x == 1 ? 0.4 : 0.0));
    }
  };
  leg(15, 0, 0.0);
  leg(25, 1, kPi / 2);
  leg(35, 0, kPi / 3);
  const ClipKinematics k = clip_kinematics(m, kFps);
  ASSERT_EQ(k.strike_knees.size(), 3u);  // in time order
  EXPECT_NEAR(k.strike_knees[0], 0.0, 0.05);
  EXPECT_NEAR(k.strike_knees[1], 90.0, 1e-3);
  EXPECT_NEAR(k.strike_knees[2], 60.0, 1e-3);
  KinematicsPool pool;
  pool.add(k);
  pool.add(k);
  EXPECT_EQ(pool.strike_knees.size(), 6u);
}

TEST(Kinematics, SpikesBonesFloorAndFloating) {
  data::Motion m = standing(20);
  // The left wrist (20) leaves its elbow (18) by 4 cm along the bone from frame 8 on: one
  // one-frame jump and a bone length that varies by 4 cm.
  for (int t = 8; t < 20; ++t) {
    const float* e = m.at(t, 18);
    float* w = m.at(t, 20);
    const double dx = w[0] - e[0], dy = w[1] - e[1], dz = w[2] - e[2], len = std::sqrt(dx * dx + dy * dy + dz * dz);
    for (int x = 0; x < 3; ++x) w[x] += static_cast<float>(0.04 * (x == 0 ? dx : x == 1 ? dy : dz) / len);
  }
  m.at(12, 10)[1] = -0.03f;  // a toe 3 cm through the floor
  ClipKinematics k = clip_kinematics(m, kFps);
  EXPECT_EQ(k.spike_frames, 1);
  EXPECT_EQ(k.spike_candidates, 17);
  EXPECT_NEAR(k.bone_variation, 0.04, 1e-5);
  EXPECT_EQ(k.penetrating_frames, 1);
  EXPECT_NEAR(k.max_penetration, 0.03, 1e-6);
  data::Motion high = standing(10);
  for (int t = 3; t < 10; ++t)
    for (int j = 0; j < 22; ++j) high.at(t, j)[1] += 0.1f;
  k = clip_kinematics(high, kFps);
  EXPECT_EQ(k.floating_frames, 7);
  EXPECT_EQ(k.spike_frames, 1) << "the whole body jumps 10 cm between frames 2 and 3";
}

TEST(Kinematics, PercentileAndPooling) {
  EXPECT_DOUBLE_EQ(percentile({4, 1, 3, 2}, 50), 2.5);
  EXPECT_DOUBLE_EQ(percentile({4, 1, 3, 2}, 25), 1.75);
  EXPECT_DOUBLE_EQ(percentile({4, 1, 3, 2}, 0), 1);
  EXPECT_DOUBLE_EQ(percentile({4, 1, 3, 2}, 100), 4);
  EXPECT_TRUE(std::isnan(percentile({}, 50)));
  EXPECT_DOUBLE_EQ(mean_of({4, 1, 3, 2}), 2.5);
  EXPECT_DOUBLE_EQ(share_above({4, 1, 3, 2}, 2), 0.5);
  EXPECT_DOUBLE_EQ(share_above({4, 1, 3, 2}, 4), 0.0);
  EXPECT_TRUE(std::isnan(mean_of({})));
  EXPECT_TRUE(std::isnan(share_above({}, 0)));
  KinematicsPool pool;
  pool.add(clip_kinematics(two_feet(), kFps));
  pool.add(clip_kinematics(standing(5), kFps));
  EXPECT_EQ(pool.clips, 2);
  EXPECT_EQ(pool.frames, 45);
  EXPECT_EQ(pool.speed[7].size(), 39u + 4u);
  EXPECT_EQ(pool.step_lengths.size(), 2u);
  EXPECT_EQ(pool.cadences.size(), 1u) << "a clip without strikes has no cadence";
}

TEST(Kinematics, BadShapesAreErrors) {
  data::Motion m{4, 21, std::vector<float>(4 * 21 * 3)};
  EXPECT_THROW(clip_kinematics(m, kFps), Error);
  data::Motion empty{0, 22, {}};
  EXPECT_THROW(clip_kinematics(empty, kFps), Error);
  EXPECT_THROW(clip_kinematics(standing(4), 0.0), Error);
  EXPECT_THROW(joint_derivative(standing(4), 0, 4, kFps), Error);
}

// An edit's seam at frame 4 of 8: joints 1..21 move +x 1 cm a frame, then from frame 4 on start
// 0.5 m ahead and move 3 cm a frame; joint 0 stands still. Position step: 21/22 of
// |0.5 - 0.03| = 0.47 m; velocity change: 21/22 of |0.03 - 0.01| * 20 = 0.4 m/s.
TEST(Kinematics, SeamJumpOfAConstructedEdit) {
  data::Motion m = standing(8);
  for (int t = 0; t < 8; ++t)
    for (int j = 1; j < 22; ++j) m.at(t, j)[0] += static_cast<float>(t < 4 ? 0.01 * t : 0.5 + 0.03 * (t - 4));
  const SeamJump seam = seam_jump(m, 4, kFps);
  EXPECT_NEAR(seam.position, 21.0 / 22 * 0.47, 1e-6);
  EXPECT_NEAR(seam.velocity, 21.0 / 22 * 0.4, 1e-5);
  // Away from the seam (frame 2: steps of 1 cm before and after) only the motion's own step shows.
  const SeamJump smooth = seam_jump(m, 2, kFps);
  EXPECT_NEAR(smooth.position, 21.0 / 22 * 0.01, 1e-6);
  EXPECT_NEAR(smooth.velocity, 0.0, 1e-5);
  // A still body has no seam; a boundary needs two frames on each side.
  EXPECT_NEAR(seam_jump(standing(8), 4, kFps).position, 0.0, 1e-12);
  EXPECT_THROW(seam_jump(m, 1, kFps), Error);
  EXPECT_THROW(seam_jump(m, 7, kFps), Error);
}

}  // namespace
}  // namespace coamd::eval
