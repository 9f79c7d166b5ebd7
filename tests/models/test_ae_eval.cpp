#include "eval/ae_eval.h"

#include <gtest/gtest.h>

#include <random>

#include "data/skeleton.h"

namespace coamd::eval {
namespace {

constexpr int kJoints = 22, kFrames = 9;

std::vector<float> random_clip(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
  std::vector<float> x(kFrames * kJoints * 3);
  for (float& v : x) v = dist(rng);
  return x;
}

float& at(std::vector<float>& x, int t, int j, int c) { return x[(size_t(t) * kJoints + j) * 3 + c]; }

TEST(ReconstructionErrors, ConstantOffsetIsAPureJointError) {
  const std::vector<float> truth = random_clip(1);
  std::vector<float> pred = truth;
  for (int t = 0; t < kFrames; ++t)
    for (int j = 0; j < kJoints; ++j) at(pred, t, j, 0) += 0.003f, at(pred, t, j, 1) += 0.004f;
  ReconstructionErrors e(data::smpl22().bone_ref);
  e.add(pred.data(), truth.data(), kFrames);
  EXPECT_NEAR(e.mpjpe_mm(), 5.0, 1e-3);
  for (double v : e.per_joint_mm()) EXPECT_NEAR(v, 5.0, 1e-3);
  EXPECT_NEAR(e.bone_mm(), 0.0, 1e-3);
  EXPECT_NEAR(e.motion_mm(), 0.0, 1e-3);
  EXPECT_EQ(e.frames(), kFrames);
}

TEST(ReconstructionErrors, DriftIsAMotionError) {
  const std::vector<float> truth = random_clip(2);
  std::vector<float> pred = truth;
  for (int t = 0; t < kFrames; ++t)
    for (int j = 0; j < kJoints; ++j) at(pred, t, j, 2) += 0.001f * t;  // 1 mm per frame
  ReconstructionErrors e(data::smpl22().bone_ref);
  e.add(pred.data(), truth.data(), kFrames);
  EXPECT_NEAR(e.motion_mm(), 1.0, 1e-3);
  EXPECT_NEAR(e.mpjpe_mm(), (kFrames - 1) / 2.0, 1e-3);  // mean of 0 .. 8 mm
  EXPECT_NEAR(e.bone_mm(), 0.0, 1e-3);
  EXPECT_NEAR(mpjpe_mm(pred.data(), truth.data(), kFrames - 4, kFrames, kJoints), 6.5, 1e-3);
}

TEST(ReconstructionErrors, OneDisplacedJointErrsOnItsTwoBones) {
  const auto& sk = data::smpl22();
  const int knee = sk.joint("l_knee");
  ASSERT_GE(knee, 0);
  const std::vector<float> truth = random_clip(3);
  std::vector<float> pred = truth;
  for (int t = 0; t < kFrames; ++t) at(pred, t, knee, 1) += 0.01f;
  ReconstructionErrors e(sk.bone_ref);
  e.add(pred.data(), truth.data(), kFrames);
  const std::vector<double> per_joint = e.per_joint_mm();
  for (int j = 0; j < kJoints; ++j) EXPECT_NEAR(per_joint[j], j == knee ? 10.0 : 0.0, 1e-3) << j;
  // The knee's own bone and the ankle's bone to it; 21 bones per frame (spine3's is zero).
  int users = 0;
  for (int j = 0; j < kJoints; ++j) users += sk.bone_ref[j] == knee && j != knee;
  EXPECT_NEAR(e.bone_mm(), 10.0 * (1 + users) / 21.0, 1e-3);
  EXPECT_NEAR(e.motion_mm(), 0.0, 1e-3);
}

}  // namespace
}  // namespace coamd::eval
