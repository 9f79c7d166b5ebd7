// Kinematic clean-up of generated motion (SMPL-22 joints in metres, Y up): the networks predict
// joint positions, not a skeleton, so their bones stretch by centimetres (decimetres in a raised
// arm) and their planted feet slide. What `coamd generate` / `coamd edit`, the C API and Python
// write is cleaned unless asked for the network's own output (--raw); `coamd eval generation`
// judges the raw output unless told otherwise (the paper's protocol). Two steps, in this order:
//
//   bones  every bone takes a fixed length, from the root outwards (the pelvis is kept): each leg
//          by two-bone IK from the hip towards the network's ankle, so that feet stay where it put
//          them when the leg reaches; the toe keeps the network's height, the foot pitching about
//          the ankle (the network shortens a planted foot to keep its toe on the floor); every
//          other bone, arms included, along the network's direction, y_j = y_p + len_j * unit(x_j
//          - x_p) (an elbow solved by IK flips where the network's arm is nearly straight, and an
//          arm has no one side its elbow points to). Lengths: the motion's own per-bone medians,
//          or the caller's. A knee bends towards the network's, but always a little forwards, so
//          that a nearly straight leg does not flip from frame to frame; and the reach is soft:
//          within kSoftReach of the straight leg the distance approaches full length
//          exponentially, since at full stretch the knee's offset has no bound per unit of distance.
//   feet   a foot is planted where eval::foot_contacts says so (what the kinematic measures
//          count), or where it is low (the same heights) and slower than the other foot but under
//          kMaxSlideSpeed: the network's stance foot often slides at the body's speed. Each run of planted
//          frames pins the toe's horizontal position to its mean over the run, by an offset of at
//          most kMaxFootShift (beyond that the foot slides, as it did); the foot moves rigidly by the
//          offset and the knee follows by the same IK. Between runs the offset is interpolated
//          linearly when they are at most 2 (kBlendFrames + 1) frames apart, else it fades to zero
//          over kBlendFrames frames, so nothing jumps.
//
// Frozen frames (an edit's kept frames) are never written: a run that reaches them is pinned
// where they put the toe (interpolated between the two when it reaches frozen frames on both
// sides), offsets fade to zero at them, and the kBlendFrames frames beside them blend from the
// network's pose (which meets them) into the cleaned one, so that a seam does not jump; their
// bones are between the network's lengths and the fixed ones.
#pragma once

#include <cstdint>
#include <vector>

#include "data/motion.h"

namespace coamd::generate {

inline constexpr int kBlendFrames = 4;
inline constexpr double kSoftReach = 0.03;     // of a limb's length
inline constexpr double kMaxFootShift = 0.15;  // m
inline constexpr double kMaxSlideSpeed = 2.0;  // m/s: a low foot faster than this is swinging

struct CleanupReport {
  double bone_change = 0;      // m: the largest change of a bone's length
  int locked_frames = 0;       // foot-frames planted (left and right counted apart)
  double foot_shift = 0;       // m: the largest horizontal offset given to a foot
  int out_of_reach = 0;        // foot-frames whose moved ankle the leg missed by over 1 cm
};

// Per-joint bone lengths |x_j - x_parent| (0 for the root): the median over the frames, or over
// the frames `frozen` marks when it marks any.
std::vector<double> median_bone_lengths(const data::Motion& motion, const std::vector<uint8_t>& frozen = {});

// Status::invalid_argument unless the motion has SMPL-22's 22 joints, `lengths` (empty:
// median_bone_lengths(motion, frozen), the kept frames' when there are any) one per joint and
// `frozen` (empty: none) one per frame; Status::numeric_error for a non-finite joint. The report's
// bone_change covers the unfrozen frames.
CleanupReport clean_motion(data::Motion& motion, double fps, const std::vector<uint8_t>& frozen = {},
                           const std::vector<double>& lengths = {});

}  // namespace coamd::generate
