// A few kinematic checks of a generated or edited motion, in metres (Y up): what `coamd generate`
// and `coamd edit` print and the tests bound. They were written before eval/kinematics was merged
// and define bone variation, foot height and skating differently from it; folding them onto
// eval::clip_kinematics (one set of definitions) is open work.
#pragma once

#include <vector>

#include "data/motion.h"
#include "data/skeleton.h"

namespace coamd::generate {

struct MotionQuality {
  double bone_cv_mean = 0, bone_cv_max = 0;  // per bone: std / mean of its length over frames
  double foot_height = 0;   // median over frames of the lowest foot joint's height above the clip's floor
  double foot_skate = 0;    // mean horizontal speed (m/s) of foot joints within 5 cm of the floor
  double step_median = 0;   // median over frame pairs of the mean joint displacement (m)
  double step_max = 0;      // the largest such one-frame step (m)
};

// The mean joint displacement from frame t - 1 to frame t, for t = 1..T-1.
std::vector<double> frame_steps(const data::Motion& motion);
// Status::invalid_argument (check_motion's) for a motion that does not fit the skeleton.
MotionQuality motion_quality(const data::Motion& motion, const data::Skeleton& skeleton);

}  // namespace coamd::generate
