// One motion clip: joint positions [frames, joints, 3] in metres, Y up.
#pragma once

#include <vector>

namespace coamd::data {

struct Motion {
  int frames = 0;
  int joints = 0;
  std::vector<float> xyz;  // [frames, joints, 3]
  float* at(int t, int j) { return xyz.data() + (static_cast<size_t>(t) * joints + j) * 3; }
  const float* at(int t, int j) const { return xyz.data() + (static_cast<size_t>(t) * joints + j) * 3; }
};

}  // namespace coamd::data
