#include "eval/kinematics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "data/skeleton.h"
#include "runtime/error.h"

namespace coamd::eval {
namespace {

constexpr int kJoints = 22;
constexpr double kPi = 3.14159265358979323846;

double distance(const float* a, const float* b, bool horizontal) {
  const double dx = a[0] - b[0], dy = horizontal ? 0.0 : a[1] - b[1], dz = a[2] - b[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

// Speed of `joint` over the frame step that frame t starts (the last frame uses the step before).
double speed_at(const data::Motion& m, int joint, int t, double fps) {
  if (m.frames < 2) return 0;
  const int a = std::min(t, m.frames - 2);
  return distance(m.at(a + 1, joint), m.at(a, joint), false) * fps;
}

}  // namespace

std::vector<double> joint_derivative(const data::Motion& m, int joint, int order, double fps) {
  require(order >= 1 && order <= 3, "kinematics: derivative order must be 1..3");
  // Binomial coefficients of the forward difference of this order, oldest frame first.
  static const std::vector<std::vector<double>> coefficients = {{-1, 1}, {1, -2, 1}, {-1, 3, -3, 1}};
  const auto& c = coefficients[order - 1];
  std::vector<double> out;
  if (m.frames <= order) return out;
  out.reserve(m.frames - order);
  const double scale = std::pow(fps, order);
  for (int t = 0; t + order < m.frames; ++t) {
    double d[3] = {0, 0, 0};
    for (int k = 0; k <= order; ++k)
      for (int x = 0; x < 3; ++x) d[x] += c[k] * m.at(t + k, joint)[x];
    out.push_back(std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) * scale);
  }
  return out;
}

std::vector<std::array<bool, 2>> foot_contacts(const data::Motion& m, double fps) {
  std::vector<std::array<bool, 2>> contact(m.frames, {false, false});
  for (int t = 0; t < m.frames; ++t)
    for (int f = 0; f < 2; ++f) {
      const bool toe = m.at(t, kFootToe[f])[1] < kContactToeHeight &&
                       speed_at(m, kFootToe[f], t, fps) < kContactSpeed;
      const bool ankle = m.at(t, kFootAnkle[f])[1] < kContactAnkleHeight &&
                         speed_at(m, kFootAnkle[f], t, fps) < kContactSpeed;
      contact[t][f] = toe || ankle;
    }
  return contact;
}

SeamJump seam_jump(const data::Motion& m, int f, double fps) {
  require(f >= 2 && f <= m.frames - 2 && m.xyz.size() == size_t(m.frames) * m.joints * 3,
          "seam_jump: frame " + std::to_string(f) + " needs two frames on each side in a motion of " +
              std::to_string(m.frames));
  SeamJump jump;
  for (int j = 0; j < m.joints; ++j) {
    double step = 0, change = 0;
    for (int c = 0; c < 3; ++c) {
      const auto p = [&](int t) { return double(m.at(t, j)[c]); };
      step += std::pow(p(f) - p(f - 1), 2);
      change += std::pow((p(f + 1) - p(f)) - (p(f - 1) - p(f - 2)), 2);
    }
    jump.position += std::sqrt(step) / m.joints;
    jump.velocity += std::sqrt(change) * fps / m.joints;
  }
  return jump;
}

ClipKinematics clip_kinematics(const data::Motion& m, double fps) {
  require(m.joints == kJoints && m.frames >= 1 && m.xyz.size() == static_cast<size_t>(m.frames) * kJoints * 3,
          "kinematics: expected a (T >= 1, 22, 3) motion, got (" + std::to_string(m.frames) + ", " +
              std::to_string(m.joints) + ", 3)");
  require(fps > 0, "kinematics: fps must be positive");
  ClipKinematics k;
  k.frames = m.frames;
  k.speed.resize(kJoints);
  k.accel.resize(kJoints);
  k.jerk.resize(kJoints);
  for (int j = 0; j < kJoints; ++j) {
    k.speed[j] = joint_derivative(m, j, 1, fps);
    k.accel[j] = joint_derivative(m, j, 2, fps);
    k.jerk[j] = joint_derivative(m, j, 3, fps);
  }
  k.mean_joint_speed.assign(k.speed[0].size(), 0.0);
  for (size_t t = 0; t < k.mean_joint_speed.size(); ++t) {
    for (int j = 0; j < kJoints; ++j) k.mean_joint_speed[t] += k.speed[j][t];
    k.mean_joint_speed[t] /= kJoints;
  }
  k.contact = foot_contacts(m, fps);

  // Strikes of both feet in time order; steps between strikes of opposite feet.
  std::vector<std::pair<int, int>> strikes;  // (frame, foot)
  for (int t = 1; t < m.frames; ++t)
    for (int f = 0; f < 2; ++f)
      if (k.contact[t][f] && !k.contact[t - 1][f]) strikes.push_back({t, f});
  for (size_t s = 1; s < strikes.size(); ++s)
    if (strikes[s].second != strikes[s - 1].second)
      k.step_lengths.push_back(distance(m.at(strikes[s].first, kFootAnkle[strikes[s].second]),
                                        m.at(strikes[s - 1].first, kFootAnkle[strikes[s - 1].second]), true));
  for (const auto& [t, f] : strikes) {
    const float *hip = m.at(t, kLegHip[f]), *knee = m.at(t, kLegKnee[f]), *ankle = m.at(t, kFootAnkle[f]);
    double thigh[3], shank[3];
    for (int x = 0; x < 3; ++x) {
      thigh[x] = double(knee[x]) - hip[x];
      shank[x] = double(ankle[x]) - knee[x];
    }
    const double along = thigh[0] * shank[0] + thigh[1] * shank[1] + thigh[2] * shank[2];
    const double lengths = distance(knee, hip, false) * distance(ankle, knee, false);
    if (lengths > 0) k.strike_knees.push_back(std::acos(std::clamp(along / lengths, -1.0, 1.0)) * 180 / kPi);
  }
  if (strikes.size() >= 2 && strikes.back().first > strikes.front().first)
    k.cadence = (strikes.size() - 1) * 60.0 * fps / (strikes.back().first - strikes.front().first);

  for (int f = 0; f < 2; ++f) {
    int lift = -1;  // first frame of the current swing
    for (int t = 1; t < m.frames; ++t) {
      if (!k.contact[t][f] && k.contact[t - 1][f]) lift = t;
      if (k.contact[t][f] && !k.contact[t - 1][f] && lift >= 0) {
        double peak = -std::numeric_limits<double>::infinity();
        for (int u = lift; u < t; ++u) peak = std::max<double>(peak, m.at(u, kFootAnkle[f])[1]);
        k.clearances.push_back(peak);
        lift = -1;
      }
    }
    for (int joint : {kFootToe[f], kFootAnkle[f]}) {
      double lowest = std::numeric_limits<double>::infinity();
      for (int t = 0; t < m.frames; ++t) lowest = std::min<double>(lowest, m.at(t, joint)[1]);
      const double height = lowest + kSkateHeight;
      for (int t = 0; t + 1 < m.frames; ++t)
        if (m.at(t, joint)[1] < height && m.at(t + 1, joint)[1] < height)
          k.skate_speeds.push_back(distance(m.at(t + 1, joint), m.at(t, joint), true) * fps);
    }
  }

  const auto& parents = data::smpl22().parents;
  for (int t = 0; t < m.frames; ++t) {
    double lowest = std::numeric_limits<double>::infinity();
    for (int j = 0; j < kJoints; ++j) lowest = std::min<double>(lowest, m.at(t, j)[1]);
    k.penetrating_frames += lowest < -kFloorTolerance;
    k.floating_frames += lowest > kFloatHeight;
    k.max_penetration = std::max(k.max_penetration, -lowest);
  }
  for (int j = 1; j < kJoints; ++j) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (int t = 0; t < m.frames; ++t) {
      const double len = distance(m.at(t, j), m.at(t, parents[j]), false);
      lo = std::min(lo, len);
      hi = std::max(hi, len);
    }
    k.bone_variation = std::max(k.bone_variation, hi - lo);
  }

  for (int s = 1; s + 1 < static_cast<int>(m.frames) - 1; ++s) {
    ++k.spike_candidates;
    for (int j = 0; j < kJoints; ++j) {
      const double v = k.speed[j][s];
      if (v > kSpikeMinSpeed && v > kSpikeRatio * std::max(k.speed[j][s - 1], k.speed[j][s + 1])) {
        ++k.spike_frames;
        break;
      }
    }
  }
  return k;
}

double percentile(std::vector<double> values, double q) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  const double pos = std::clamp(q, 0.0, 100.0) / 100.0 * (values.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (pos - lo) * (values[hi] - values[lo]);
}

double mean_of(const std::vector<double>& values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  double sum = 0;
  for (double v : values) sum += v;
  return sum / values.size();
}

double share_above(const std::vector<double>& values, double threshold) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  return static_cast<double>(std::count_if(values.begin(), values.end(),
                                           [&](double v) { return v > threshold; })) /
         values.size();
}

void KinematicsPool::add(const ClipKinematics& k) {
  auto append = [](std::vector<double>& to, const std::vector<double>& from) {
    to.insert(to.end(), from.begin(), from.end());
  };
  if (speed.empty()) {
    speed.resize(kJoints);
    accel.resize(kJoints);
    jerk.resize(kJoints);
  }
  ++clips;
  frames += k.frames;
  for (int j = 0; j < kJoints; ++j) {
    append(speed[j], k.speed[j]);
    append(accel[j], k.accel[j]);
    append(jerk[j], k.jerk[j]);
  }
  append(step_lengths, k.step_lengths);
  if (k.cadence > 0) cadences.push_back(k.cadence);
  append(clearances, k.clearances);
  append(strike_knees, k.strike_knees);
  append(skate_speeds, k.skate_speeds);
  bone_variations.push_back(k.bone_variation);
  penetrating_frames += k.penetrating_frames;
  floating_frames += k.floating_frames;
  spike_frames += k.spike_frames;
  spike_candidates += k.spike_candidates;
  max_penetration = std::max(max_penetration, k.max_penetration);
}

}  // namespace coamd::eval
