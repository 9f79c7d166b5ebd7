#include "generate/motion_quality.h"

#include <algorithm>
#include <cmath>

namespace coamd::generate {
namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

double distance(const float* a, const float* b) {
  return std::sqrt(double(a[0] - b[0]) * (a[0] - b[0]) + double(a[1] - b[1]) * (a[1] - b[1]) +
                   double(a[2] - b[2]) * (a[2] - b[2]));
}

}  // namespace

std::vector<double> frame_steps(const data::Motion& m) {
  std::vector<double> steps;
  for (int t = 1; t < m.frames; ++t) {
    double sum = 0;
    for (int j = 0; j < m.joints; ++j) sum += distance(m.at(t, j), m.at(t - 1, j));
    steps.push_back(sum / m.joints);
  }
  return steps;
}

MotionQuality motion_quality(const data::Motion& m, const data::Skeleton& skeleton) {
  data::check_motion(m, skeleton, "motion_quality");
  MotionQuality q;
  int bones = 0;
  for (int j = 0; j < m.joints; ++j) {
    if (skeleton.parents[j] < 0) continue;
    double sum = 0, sum2 = 0;
    for (int t = 0; t < m.frames; ++t) {
      const double len = distance(m.at(t, j), m.at(t, skeleton.parents[j]));
      sum += len;
      sum2 += len * len;
    }
    const double mean = sum / m.frames, var = std::max(0.0, sum2 / m.frames - mean * mean);
    const double cv = mean > 0 ? std::sqrt(var) / mean : 0;
    q.bone_cv_mean += cv;
    q.bone_cv_max = std::max(q.bone_cv_max, cv);
    ++bones;
  }
  if (bones) q.bone_cv_mean /= bones;

  std::vector<int> feet;
  for (const char* name : {"l_ankle", "r_ankle", "l_foot", "r_foot"})
    if (skeleton.joint(name) >= 0) feet.push_back(skeleton.joint(name));
  if (!feet.empty()) {
    double floor = INFINITY;
    for (int t = 0; t < m.frames; ++t)
      for (int j : feet) floor = std::min(floor, double(m.at(t, j)[1]));
    std::vector<double> lowest;
    double skate = 0;
    int contacts = 0;
    constexpr double kContact = 0.05;  // metres above the floor
    for (int t = 0; t < m.frames; ++t) {
      double low = INFINITY;
      for (int j : feet) {
        const float* p = m.at(t, j);
        low = std::min(low, double(p[1]));
        if (t > 0 && p[1] - floor < kContact) {
          const float* prev = m.at(t - 1, j);
          skate += std::hypot(double(p[0] - prev[0]), double(p[2] - prev[2])) * skeleton.fps;
          ++contacts;
        }
      }
      lowest.push_back(low - floor);
    }
    q.foot_height = median(lowest);
    q.foot_skate = contacts ? skate / contacts : 0;
  }
  const std::vector<double> steps = frame_steps(m);
  q.step_median = median(steps);
  q.step_max = steps.empty() ? 0 : *std::max_element(steps.begin(), steps.end());
  return q;
}

}  // namespace coamd::generate
