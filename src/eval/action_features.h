// What a motion does, in a few numbers a prompt can be checked against ("walks forward" travels
// forward, "raises the left hand" lifts the left wrist). Joint positions (T, 22, 3) in metres, Y up,
// SMPL-22 order. The body's facing at the first frame defines forward and left:
//   facing         data::facing_xz: forward = up x across, across = (r_hip - l_hip) + (r_shoulder - l_shoulder)
//   travel         the pelvis's displacement from the first to the last frame, along forward and along left
//   turn           the change of facing from the first to the last frame, degrees, positive to the left
//   hand lift      per hand, the highest the wrist gets above its first-frame height
//   lowest pelvis  the pelvis's lowest height over the clip
#pragma once

#include "data/motion.h"

namespace coamd::eval {

struct ActionFeatures {
  double forward_travel = 0, left_travel = 0;  // m
  double turn_degrees = 0;
  double left_hand_lift = 0, right_hand_lift = 0;  // m
  double lowest_pelvis = 0;                        // m
};

// Status::invalid_argument unless the motion has the SMPL-22 joints and a frame; Status::numeric_error
// when the first or last frame's hips and shoulders give no facing.
ActionFeatures action_features(const data::Motion& m);

}  // namespace coamd::eval
