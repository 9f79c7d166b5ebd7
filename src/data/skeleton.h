// Skeletons of the motion datasets (model-spec §1.4): joint names, anatomical parents, the
// kinematic chains used for drawing, the left/right mirror map, the joints that define the facing
// direction, and the bone reference of each joint used by the bone stream.
#pragma once

#include <string>
#include <vector>

namespace coamd::data {

struct Skeleton {
  std::string name;                       // "smpl22" (HumanML3D) or "kit21" (KIT-ML)
  std::vector<std::string> joint_names;
  std::vector<int> parents;               // anatomical parent, -1 for the root
  std::vector<std::vector<int>> chains;   // kinematic chains (root first)
  std::vector<int> mirror;                // joint that j becomes under a left/right mirror
  std::vector<int> bone_ref;              // bone_j = P_j - P_bone_ref[j]
  int r_hip, l_hip, r_shoulder, l_shoulder;  // facing: across = (r_hip - l_hip) + (r_sh - l_sh)
  double fps;                             // frame rate of the dataset's files
  int min_frames;                         // length filter of the loaders: min_frames <= T < 200
  int num_joints() const { return static_cast<int>(joint_names.size()); }
  int dims() const { return 3 * num_joints(); }
  int joint(const std::string& joint_name) const;  // index, or -1 when unknown
};

// HumanML3D's 22 SMPL joints; bone_ref = CoAMD's t2m pairs (spine pointing up to spine3, whose
// bone is zero).
const Skeleton& smpl22();

// KIT-ML's 21 MMM joints. bone_ref = CoAMD's kit pairs, except that joint 17 refers to its
// anatomical parent 16: the released 17->10 pairs a leg joint with a wrist, which no other pair
// does and breaks the left/right symmetry of the list (its mirror 12 refers to 11).
const Skeleton& kit21();

// "smpl22"/"humanml3d"/"t2m" or "kit21"/"kit"; Status::invalid_argument otherwise.
const Skeleton& skeleton_by_name(const std::string& name);

}  // namespace coamd::data
