// Reading one motion from a file for the output commands (render, export-bvh): a .npy of joint
// positions (T, J, 3) in metres, or a .bvh through the importer (bvh.h).
#pragma once

#include <string>

#include "data/bvh.h"
#include "data/motion.h"
#include "data/skeleton.h"

namespace coamd::data {

// The joint map of a BVH file: read from `map_path`, or, when it is empty, the file's own joint
// names (a file coamd wrote); Status::invalid_argument naming `bvh_path` when they are not the
// skeleton's.
JointMap bvh_joint_map(const Bvh& bvh, const std::string& bvh_path, const std::string& map_path,
                       const Skeleton& skeleton);

// A .npy (float32 or float64, shape (T, J, 3)) or a .bvh (centimetres, resampled to the skeleton's
// frame rate; floored when a map is given, since a coamd file already holds the motion's own
// heights), checked with check_motion. Status::invalid_argument for another extension or shape.
Motion read_motion_file(const std::string& path, const Skeleton& skeleton, const std::string& bvh_map = "");

}  // namespace coamd::data
