#include "data/skeleton.h"

#include "runtime/error.h"

namespace coamd::data {

int Skeleton::joint(const std::string& joint_name) const {
  for (int j = 0; j < num_joints(); ++j)
    if (joint_names[j] == joint_name) return j;
  return -1;
}

const Skeleton& smpl22() {
  static const Skeleton skeleton{
      "smpl22",
      {"pelvis", "l_hip", "r_hip", "spine1", "l_knee", "r_knee", "spine2", "l_ankle", "r_ankle",
       "spine3", "l_foot", "r_foot", "neck", "l_collar", "r_collar", "head", "l_shoulder",
       "r_shoulder", "l_elbow", "r_elbow", "l_wrist", "r_wrist"},
      {-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19},
      {{0, 2, 5, 8, 11}, {0, 1, 4, 7, 10}, {0, 3, 6, 9, 12, 15}, {9, 14, 17, 19, 21}, {9, 13, 16, 18, 20}},
      {0, 2, 1, 3, 5, 4, 6, 8, 7, 9, 11, 10, 12, 14, 13, 15, 17, 16, 19, 18, 21, 20},
      {3, 0, 0, 6, 1, 2, 9, 4, 5, 9, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19},
      2, 1, 17, 16,
      20.0,
      40};
  return skeleton;
}

// The MMM joint names as KIT-ML lists them. The facing joints follow the HumanML3D pipeline's
// KIT setting (r_hip, l_hip, r_shoulder, l_shoulder = 11, 16, 5, 8).
const Skeleton& kit21() {
  static const Skeleton skeleton{
      "kit21",
      {"root", "BP", "BT", "BLN", "BUN", "LS", "LE", "LW", "RS", "RE", "RW", "LH", "LK", "LA",
       "LMrot", "LF", "RH", "RK", "RA", "RMrot", "RF"},
      {-1, 0, 1, 2, 3, 3, 5, 6, 3, 8, 9, 0, 11, 12, 13, 14, 0, 16, 17, 18, 19},
      {{0, 11, 12, 13, 14, 15}, {0, 16, 17, 18, 19, 20}, {0, 1, 2, 3, 4}, {3, 5, 6, 7}, {3, 8, 9, 10}},
      {0, 1, 2, 3, 4, 8, 9, 10, 5, 6, 7, 16, 17, 18, 19, 20, 11, 12, 13, 14, 15},
      {1, 2, 3, 4, 3, 3, 5, 6, 3, 8, 9, 0, 11, 12, 13, 14, 0, 16, 17, 18, 19},
      11, 16, 5, 8,
      12.5,
      24};
  return skeleton;
}

const Skeleton& skeleton_by_name(const std::string& name) {
  if (name == "smpl22" || name == "humanml3d" || name == "t2m") return smpl22();
  if (name == "kit21" || name == "kit") return kit21();
  fail(Status::invalid_argument, "unknown skeleton '" + name + "' (expected smpl22 or kit21)");
}

}  // namespace coamd::data
