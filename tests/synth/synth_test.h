// Helpers of the synth tests: distances and foot-contact statistics over many clips.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "data/animator.h"

namespace coamd::data::synth_test {

inline double distance(const float* a, const float* b) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}
inline double horizontal(const float* a, const float* b) {
  const double dx = a[0] - b[0], dz = a[2] - b[2];
  return std::sqrt(dx * dx + dz * dz);
}

struct FootStats {
  int64_t planted_frames = 0;
  double lowest_joint = 1e9;                     // over every joint and frame
  double planted_min_lo = 1e9, planted_min_hi = -1e9;  // range of the lowest foot joint while planted
  // A planted foot rolls from the heel (the ankle turns about a point under it) to the toe (the
  // toe stays): its drift at a frame is the smaller of the ankle's and the toe's horizontal move
  // from where the contact began.
  double max_drift = 0;   // largest over the planted frames
  int64_t contacts = 0, drifting = 0;  // contacts, and those whose drift passes 3 cm
  double max_slide = 0;   // largest per-frame move of a toe flat on the floor (toe < 2 cm, ankle < 8.5 cm)
  double mean_slide = 0;
  double sliding = 0;     // fraction of those frames that move more than 1 cm (0.2 m/s)
};

// Statistics over clips [0, clips) of dataset `seed`. The planted flags come from the animator; the
// slide measure uses heights only, so it does not trust them.
inline FootStats foot_stats(uint64_t seed, int clips) {
  FootStats s;
  int64_t grounded = 0;
  double slide_sum = 0;
  const int ankle[2] = {7, 8}, toe[2] = {10, 11};
  for (int i = 0; i < clips; ++i) {
    const SynthClip clip = synthesize_clip(seed, i);
    const Motion& m = clip.motion;
    for (int t = 0; t < m.frames; ++t) {
      for (int j = 0; j < m.joints; ++j) s.lowest_joint = std::min<double>(s.lowest_joint, m.at(t, j)[1]);
      if (clip.contact[t][0] || clip.contact[t][1]) {
        ++s.planted_frames;
        double low = 1e9;
        for (int j : {7, 8, 10, 11}) low = std::min<double>(low, m.at(t, j)[1]);
        s.planted_min_lo = std::min(s.planted_min_lo, low);
        s.planted_min_hi = std::max(s.planted_min_hi, low);
      }
    }
    for (int f = 0; f < 2; ++f) {
      int begin = -1;
      bool drifted = false;
      for (int t = 0; t < m.frames; ++t) {
        if (!clip.contact[t][f]) {
          begin = -1;
          continue;
        }
        if (begin < 0) {
          begin = t;
          drifted = false;
          ++s.contacts;
        }
        const double drift = std::min(horizontal(m.at(t, ankle[f]), m.at(begin, ankle[f])),
                                      horizontal(m.at(t, toe[f]), m.at(begin, toe[f])));
        s.max_drift = std::max(s.max_drift, drift);
        if (drift > 0.03 && !drifted) ++s.drifting;
        drifted = drifted || drift > 0.03;
      }
      for (int t = 1; t < m.frames; ++t) {
        auto flat = [&](int u) { return m.at(u, toe[f])[1] < 0.02f && m.at(u, ankle[f])[1] < 0.085f; };
        if (!flat(t) || !flat(t - 1)) continue;
        const double d = horizontal(m.at(t, toe[f]), m.at(t - 1, toe[f]));
        s.max_slide = std::max(s.max_slide, d);
        slide_sum += d;
        ++grounded;
        s.sliding += d > 0.01;
      }
    }
  }
  s.mean_slide = grounded ? slide_sum / grounded : 0;
  s.sliding = grounded ? s.sliding / grounded : 0;
  return s;
}

}  // namespace coamd::data::synth_test
