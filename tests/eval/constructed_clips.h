// Clips built by hand for the kinematics tests, with statistics that can be worked out on paper.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "data/motion.h"
#include "eval/kinematics.h"

namespace coamd::eval::test {

constexpr double kFps = 20.0;

// A standing body: joint j at (0.05 j, 0.3 + 0.05 j, 0), ankles 7 cm up and toes on the floor.
inline data::Motion standing(int frames) {
  data::Motion m{frames, 22, std::vector<float>(static_cast<size_t>(frames) * 22 * 3)};
  for (int t = 0; t < frames; ++t)
    for (int j = 0; j < 22; ++j) {
      float* p = m.at(t, j);
      p[0] = 0.05f * j;
      p[1] = 0.3f + 0.05f * j;
      p[2] = 0;
    }
  for (int t = 0; t < frames; ++t)
    for (int f = 0; f < 2; ++f) {
      m.at(t, kFootAnkle[f])[1] = 0.07f;
      m.at(t, kFootToe[f])[1] = 0.0f;
    }
  return m;
}

inline void place_foot(data::Motion& m, int t, int f, double x, double ankle_y, double z) {
  float* a = m.at(t, kFootAnkle[f]);
  float* toe = m.at(t, kFootToe[f]);
  a[0] = toe[0] = static_cast<float>(x);
  a[1] = static_cast<float>(ankle_y);
  toe[1] = static_cast<float>(ankle_y - 0.07);
  a[2] = static_cast<float>(z);
  toe[2] = static_cast<float>(z + 0.12);
}

// Two feet, 40 frames: the left foot plants at z = 0, 0.8, 1.6 (swings over frames 10-14 and
// 30-34, ankle peaks 0.25 and 0.20 m), the right one at z = 0.4 and 1.2 (swing 20-24, peak 0.30 m)
// and then slides 2 cm a frame over frames 31-35.
inline data::Motion two_feet() {
  data::Motion m = standing(40);
  const double peaks[3] = {0.25, 0.30, 0.20};
  auto swing = [&](int f, int first, double z0, double z1, double peak) {
    const double lift[5] = {0.15, 0.2, peak, 0.2, 0.15};
    for (int i = 0; i < 5; ++i) place_foot(m, first + i, f, f == 0 ? 0.1 : -0.1, lift[i], z0 + (z1 - z0) * (i + 1) / 6);
  };
  for (int t = 0; t < 40; ++t) {
    place_foot(m, t, 0, 0.1, 0.07, t < 10 ? 0.0 : t < 30 ? 0.8 : 1.6);
    place_foot(m, t, 1, -0.1, 0.07, t < 20 ? 0.4 : 1.2 + 0.02 * std::clamp(t - 30, 0, 5));
  }
  swing(0, 10, 0.0, 0.8, peaks[0]);
  swing(1, 20, 0.4, 1.2, peaks[1]);
  swing(0, 30, 0.8, 1.6, peaks[2]);
  return m;
}

}  // namespace coamd::eval::test
