#include "eval/action_features.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "data/canonicalize.h"
#include "data/skeleton.h"

namespace coamd::eval {
namespace {

Eigen::Vector3d joint(const data::Motion& m, int t, int j) {
  const float* p = m.at(t, j);
  return {p[0], p[1], p[2]};
}

// Canonicalisation's facing direction, on the floor plane.
Eigen::Vector3d facing(const data::Motion& m, int t, const data::Skeleton& s) {
  const auto [x, z] = data::facing_xz(m, t, s);
  return {x, 0.0, z};
}

}  // namespace

ActionFeatures action_features(const data::Motion& m) {
  const data::Skeleton& s = data::smpl22();
  data::check_motion(m, s, "action_features");
  constexpr int kPelvis = 0, kLeftWrist = 20, kRightWrist = 21;
  const int last = m.frames - 1;
  const Eigen::Vector3d forward = facing(m, 0, s);
  const Eigen::Vector3d left = Eigen::Vector3d::UnitY().cross(forward);  // up x forward points left
  ActionFeatures f;
  const Eigen::Vector3d travel = joint(m, last, kPelvis) - joint(m, 0, kPelvis);
  f.forward_travel = travel.dot(forward);
  f.left_travel = travel.dot(left);
  const Eigen::Vector3d end = facing(m, last, s);
  f.turn_degrees = std::atan2(forward.cross(end).y(), forward.dot(end)) * 180.0 / M_PI;
  f.lowest_pelvis = joint(m, 0, kPelvis).y();
  for (int t = 0; t < m.frames; ++t) {
    f.left_hand_lift = std::max(f.left_hand_lift, joint(m, t, kLeftWrist).y() - joint(m, 0, kLeftWrist).y());
    f.right_hand_lift = std::max(f.right_hand_lift, joint(m, t, kRightWrist).y() - joint(m, 0, kRightWrist).y());
    f.lowest_pelvis = std::min(f.lowest_pelvis, joint(m, t, kPelvis).y());
  }
  return f;
}

}  // namespace coamd::eval
