// BVH motion capture import: the hierarchy (any channel order; position channels on any joint,
// replacing that joint's OFFSET), the motion, forward kinematics in double, a joint-mapping file
// onto a dataset skeleton, unit scale, flooring, linear resampling, optional canonicalisation.
// Every parse error is Status::format_error naming the file and line.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "data/motion.h"
#include "data/skeleton.h"

namespace coamd::data {

enum class BvhChannel { x_position, y_position, z_position, x_rotation, y_rotation, z_rotation };

struct BvhJoint {
  std::string name;    // end sites are named "<parent>/End Site"
  int parent = -1;
  std::array<double, 3> offset{};
  std::vector<BvhChannel> channels;  // in file order
  int first_channel = 0;             // index of channels[0] within a frame's values
};

struct Bvh {
  std::vector<BvhJoint> joints;  // parents before children
  int channels = 0;              // values per frame
  int frames = 0;
  double frame_time = 0.0;       // seconds
  std::vector<double> values;    // [frames, channels]
  int joint(const std::string& name) const;  // -1 when absent
};

Bvh parse_bvh(const std::string& text, const std::string& file);
Bvh read_bvh(const std::string& path);

// Global positions [frames, joints, 3] of every joint (end sites included), in file units.
// Rotation channels compose in the order listed (R = R_1 R_2 R_3, column vectors), degrees.
std::vector<double> bvh_positions(const Bvh& bvh);

// Which rig joints give each skeleton joint: one name, or two for the midpoint `mid(A, B)`.
// Text format, one line per skeleton joint, '#' starts a comment:
//   pelvis = Hips
//   spine2 = mid(Spine, Chest)
struct JointMap {
  std::vector<std::vector<std::string>> sources;  // [skeleton joint] -> 1 or 2 rig joint names
};
JointMap parse_joint_map(const std::string& text, const std::string& file, const Skeleton& skeleton);
JointMap read_joint_map(const std::string& path, const Skeleton& skeleton);

struct BvhImportOptions {
  double scale = 0.01;        // file units to metres (0.01 for centimetres)
  double fps = 20.0;          // output frame rate
  bool floor = true;          // shift so the lowest mapped joint over the clip is at y = 0
  bool canonicalize = false;  // HumanML3D canonical frame (canonicalize.h) after resampling
};

// Mapped, scaled, floored (at the source rate), resampled at t = k / fps for
// k = 0 .. floor((n - 1) * fps * frame_time), optionally canonicalised. Status::invalid_argument
// when the map names a joint the file lacks.
Motion import_bvh(const Bvh& bvh, const JointMap& map, const Skeleton& skeleton,
                  const BvhImportOptions& options = {});

// The identity map when the file has a joint named after every skeleton joint (a file that
// motion_to_bvh wrote), else an empty map (no sources).
JointMap own_joint_map(const Bvh& bvh, const Skeleton& skeleton);

// --- export ---------------------------------------------------------------------------------------

struct BvhExportOptions {
  double scale = 100.0;  // metres to file units: centimetres, the importer's default unit
  double fps = 20.0;     // the motion's frame rate
  // Position channels on every joint too, holding each frame's own bone vector in the parent's
  // frame: bones then change length, but any motion comes back exactly (one whose bone lengths
  // vary, as a generated or resampled one does, included). Off: a rigid rig.
  bool stretch = false;
};

// A motion on the SMPL-22 skeleton as joint rotations: the hierarchy's offsets come from the
// motion's mean bone lengths (T-pose directions for limbs and spine, the mean pelvis and chest
// layout for their three children), the root has position channels, every joint Zrotation
// Xrotation Yrotation. Joints are named as in the skeleton, so own_joint_map recognises the file.
// Forward kinematics of the result reproduces the motion up to the variation of its bone lengths
// (exactly with `stretch`; bvh.cpp says how the rotations are chosen). Status::invalid_argument for another skeleton, a
// motion of the wrong shape, no frames, or a non-finite value.
Bvh motion_to_bvh(const Motion& motion, const Skeleton& skeleton, const BvhExportOptions& options = {});

// BVH text of a hierarchy in parents-before-children depth-first order (as parse_bvh returns it).
std::string format_bvh(const Bvh& bvh);

// format_bvh, written atomically.
void write_bvh(const std::string& path, const Bvh& bvh);

}  // namespace coamd::data
