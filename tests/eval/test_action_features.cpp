// eval/action_features: exact values on rigidly moved poses, and the procedural actions' features
// pointing the way their names say on random bodies.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "data/animator.h"
#include "eval/action_features.h"
#include "expect_error.h"
#include "op_test.h"

namespace coamd::test {
namespace {

using data::Motion;

// `pose` (one frame) turned by `degrees` about the vertical through its pelvis, then moved by (dx, dz).
Motion moved(const Motion& pose, double degrees, double dx, double dz) {
  Motion m = pose;
  const double a = degrees * M_PI / 180.0, c = std::cos(a), s = std::sin(a);
  const float px = pose.at(0, 0)[0], pz = pose.at(0, 0)[2];
  for (int j = 0; j < m.joints; ++j) {
    const double x = pose.at(0, j)[0] - px, z = pose.at(0, j)[2] - pz;
    m.at(0, j)[0] = static_cast<float>(px + c * x + s * z + dx);  // positive angles turn +z towards +x
    m.at(0, j)[2] = static_cast<float>(pz - s * x + c * z + dz);
  }
  return m;
}

Motion concat(const std::vector<Motion>& frames) {
  Motion m;
  m.joints = frames.front().joints;
  for (const Motion& f : frames) {
    m.xyz.insert(m.xyz.end(), f.xyz.begin(), f.xyz.begin() + m.joints * 3);
    ++m.frames;
  }
  return m;
}

TEST(ActionFeatures, ExactOnARigidlyMovedPose) {
  const uint64_t seed = fresh_seed();
  std::mt19937_64 rng(seed);
  SCOPED_TRACE("seed " + std::to_string(seed));
  // A standing pose of a random body, turned to a random heading.
  const Motion pose = data::animate_actions({{data::SynthAction::squat, data::Side::both, 0.0, 4.0, {}}}, 1, rng()).motion;
  // Turned to face +z exactly: forward = up x across (skeleton.h), across from hips and shoulders.
  const double ax = pose.at(0, 2)[0] - pose.at(0, 1)[0] + pose.at(0, 17)[0] - pose.at(0, 16)[0];
  const double az = pose.at(0, 2)[2] - pose.at(0, 1)[2] + pose.at(0, 17)[2] - pose.at(0, 16)[2];
  const Motion stand = moved(pose, -std::atan2(az, -ax) * 180.0 / M_PI, 0, 0);
  const double heading = std::uniform_real_distribution<double>(-180, 180)(rng);
  const Motion start = moved(stand, heading, 0, 0);
  // Its forward on the floor: heading 0 faces +z, positive headings turn towards +x (the body's left).
  const double h = heading * M_PI / 180.0, fx = std::sin(h), fz = std::cos(h);
  const double ahead = 1.7, aside = -0.4, turn = 35.0;
  // Left of forward (fx, fz) is (fz, -fx).
  Motion end = moved(start, turn, ahead * fx + aside * fz, ahead * fz - aside * fx);
  Motion mid = start;
  mid.at(0, 20)[1] += 0.6f;  // the left wrist up for one frame
  const auto f = eval::action_features(concat({start, mid, end}));
  EXPECT_NEAR(f.forward_travel, ahead, 1e-4);
  EXPECT_NEAR(f.left_travel, aside, 1e-4);
  EXPECT_NEAR(f.turn_degrees, turn, 1e-3);
  EXPECT_NEAR(f.left_hand_lift, 0.6, 1e-5);
  EXPECT_NEAR(f.right_hand_lift, 0.0, 1e-5);
  EXPECT_NEAR(f.lowest_pelvis, start.at(0, 0)[1], 1e-6);
}

TEST(ActionFeatures, ProceduralActionsPointTheWayTheirNamesSay) {
  const uint64_t seed = fresh_seed();
  std::mt19937_64 rng(seed);
  SCOPED_TRACE("seed " + std::to_string(seed));
  auto features = [&](data::SynthAction kind, data::Side side) {
    return eval::action_features(data::animate_actions({{kind, side, 0.0, 5.0, {0.5, 0.5, 0.5, 0.5}}}, 100, rng()).motion);
  };
  EXPECT_GT(features(data::SynthAction::walk_forward, data::Side::left).forward_travel, 1.5);
  EXPECT_LT(features(data::SynthAction::walk_backward, data::Side::left).forward_travel, -1.0);
  const auto raise_left = features(data::SynthAction::raise, data::Side::left);
  EXPECT_GT(raise_left.left_hand_lift, 0.4);
  EXPECT_LT(raise_left.right_hand_lift, 0.15);
  const auto raise_right = features(data::SynthAction::raise, data::Side::right);
  EXPECT_GT(raise_right.right_hand_lift, 0.4);
  EXPECT_LT(raise_right.left_hand_lift, 0.15);
  EXPECT_GT(features(data::SynthAction::turn, data::Side::left).turn_degrees, 45.0);
  EXPECT_LT(features(data::SynthAction::turn, data::Side::right).turn_degrees, -45.0);
  EXPECT_LT(features(data::SynthAction::squat, data::Side::both).lowest_pelvis, 0.75);
}

TEST(ActionFeatures, RefusesOtherSkeletons) {
  Motion m;
  m.frames = 2;
  m.joints = 21;
  m.xyz.assign(2 * 21 * 3, 0.0f);
  expect_error([&] { eval::action_features(m); }, Status::invalid_argument, {"action_features"});
}

}  // namespace
}  // namespace coamd::test
