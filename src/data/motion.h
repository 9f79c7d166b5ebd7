// One motion clip: joint positions [frames, joints, 3] in metres, Y up.
#pragma once

#include <string>
#include <vector>

namespace coamd::data {

struct Skeleton;

struct Motion {
  int frames = 0;
  int joints = 0;
  std::vector<float> xyz;  // [frames, joints, 3]
  float* at(int t, int j) { return xyz.data() + (static_cast<size_t>(t) * joints + j) * 3; }
  const float* at(int t, int j) const { return xyz.data() + (static_cast<size_t>(t) * joints + j) * 3; }
};

// Status::invalid_argument naming `what` unless the motion has the skeleton's joints, its values
// match its shape and it has frames; with `finite`, also Status::numeric_error naming the first
// NaN or Inf (frame, joint).
void check_motion(const Motion& motion, const Skeleton& skeleton, const std::string& what, bool finite = true);

}  // namespace coamd::data
