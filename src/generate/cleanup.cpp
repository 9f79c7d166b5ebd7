#include "generate/cleanup.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <string>

#include "data/skeleton.h"
#include "eval/kinematics.h"
#include "runtime/error.h"

namespace coamd::generate {
namespace {

using Vec3 = Eigen::Vector3d;
using Vec2 = Eigen::Vector2d;  // horizontal (x, z)

constexpr double kMissedReach = 0.01;  // m: an end joint further from its target is out of reach

Vec3 point(const data::Motion& m, int t, int j) {
  const float* p = m.at(t, j);
  return {p[0], p[1], p[2]};
}
void set_point(data::Motion& m, int t, int j, const Vec3& v) {
  float* p = m.at(t, j);
  for (int c = 0; c < 3; ++c) p[c] = static_cast<float>(v[c]);
}
Vec2 horizontal(const data::Motion& m, int t, int j) {
  const float* p = m.at(t, j);
  return {p[0], p[2]};
}

bool frozen_at(const std::vector<uint8_t>& frozen, int t) { return !frozen.empty() && frozen[t]; }

void check_frozen(const data::Motion& motion, const std::vector<uint8_t>& frozen, const char* what) {
  require(frozen.empty() || frozen.size() == size_t(motion.frames), std::string(what) + ": frozen has " +
                                                                         std::to_string(frozen.size()) + " flags for " +
                                                                         std::to_string(motion.frames) + " frames");
}

struct Leg {
  int hip, knee, ankle;
};
constexpr Leg kLegs[2] = {{eval::kLegHip[0], eval::kLegKnee[0], eval::kFootAnkle[0]},   // left
                          {eval::kLegHip[1], eval::kLegKnee[1], eval::kFootAnkle[1]}};  // right

// Two-bone IK: the middle and end joints for a limb from `root` with bone lengths `upper` and
// `lower` whose end should be at `target`. It bends towards the network's middle joint
// `middle_hint`, but at least a tenth of `upper` towards `bend_hint` (where the joint bends
// anatomically): a nearly straight network limb has its middle joint on either side of the line
// from frame to frame, and bending by it alone would flip the joint. A target beyond the straight
// limb's reach (or inside the folded one's) is met as closely as the limb allows.
struct LimbPose {
  Vec3 middle, end;
  bool reached;  // the end is within kMissedReach of the target
};
LimbPose reach(const Vec3& root, const Vec3& middle_hint, const Vec3& target, double upper, double lower,
               const Vec3& bend_hint) {
  const Vec3 span = target - root;
  const double wanted = span.norm();
  // Soft reach (cleanup.h): a network limb that hovers about its full length would make the middle
  // joint jump.
  const double full = upper + lower, soft = kSoftReach * full, knee_room = full - soft;
  const double distance = wanted > knee_room ? full - soft * std::exp(-(wanted - knee_room) / soft)
                                             : std::max(wanted, std::abs(upper - lower) + 1e-6);
  const Vec3 axis = wanted > 1e-9 ? Vec3(span / wanted) : Vec3(-Vec3::UnitY());
  const auto across_axis = [&](const Vec3& v) { return Vec3(v - v.dot(axis) * axis); };
  const Vec3 hint = across_axis(bend_hint).normalized();
  Vec3 pole = across_axis(middle_hint - root);
  pole += std::max(0.0, 0.1 * upper - pole.dot(hint)) * hint;
  const double along = (upper * upper - lower * lower + distance * distance) / (2 * distance);
  const double out = std::sqrt(std::max(upper * upper - along * along, 0.0));
  const Vec3 bend = pole.norm() > 1e-12 ? Vec3(pole.normalized()) : Vec3::Zero();
  return {root + along * axis + out * bend, root + distance * axis, wanted - distance <= kMissedReach};
}

// Forward: up x (right hip - left hip), where knees bend.
Vec3 body_forward(const data::Motion& m, int t, const data::Skeleton& s) {
  return Vec3::UnitY().cross(point(m, t, s.r_hip) - point(m, t, s.l_hip));
}

// Every bone to its length: the legs by IK towards the network's ankles in `raw` (so that feet
// stay where it put them), every other bone along its own direction.
double fit_bones(data::Motion& m, const data::Motion& raw, const data::Skeleton& s, const std::vector<double>& lengths,
                 const std::vector<uint8_t>& frozen) {
  double change = 0;
  std::vector<int> leg_of_ankle(m.joints, -1);
  std::vector<bool> knee(m.joints, false);
  for (int i = 0; i < 2; ++i) {
    leg_of_ankle[kLegs[i].ankle] = i;
    knee[kLegs[i].knee] = true;
  }
  for (int t = 0; t < m.frames; ++t) {
    if (frozen_at(frozen, t)) continue;
    for (int j = 1; j < m.joints; ++j)
      change = std::max(change, std::abs((point(raw, t, j) - point(raw, t, s.parents[j])).norm() - lengths[j]));
    const Vec3 forward = body_forward(raw, t, s);
    for (int j = 1; j < m.joints; ++j) {  // parents come before their children
      if (knee[j]) continue;              // placed with its leg's ankle
      if (const int i = leg_of_ankle[j]; i >= 0) {
        const Leg& leg = kLegs[i];
        const LimbPose pose = reach(point(m, t, leg.hip), point(raw, t, leg.knee), point(raw, t, leg.ankle),
                                    lengths[leg.knee], lengths[leg.ankle], forward);
        set_point(m, t, leg.knee, pose.middle);
        set_point(m, t, leg.ankle, pose.end);
        continue;
      }
      const Vec3 parent = point(m, t, s.parents[j]);
      const Vec3 bone = point(raw, t, j) - point(raw, t, s.parents[j]);
      const double length = bone.norm();
      // A zero-length bone has no direction of its own: it points up, as a standing body's does.
      Vec3 direction = length > 1e-9 ? Vec3(bone / length) : Vec3::UnitY();
      if (j == eval::kFootToe[0] || j == eval::kFootToe[1]) {
        // The network shortens a planted foot to keep its toe on the floor, so the toe keeps the
        // network's height (the foot pitches about the ankle) where the foot's length reaches it.
        // Toes point forwards at least a little: the network's foot is sometimes a few millimetres
        // long, its heading then turning from frame to frame.
        const double rise = std::clamp((raw.at(t, j)[1] - parent[1]) / std::max(lengths[j], 1e-9), -1.0, 1.0);
        const Vec2 ahead = Vec2(forward[0], forward[2]).normalized();
        Vec2 flat(direction[0], direction[2]);
        flat += std::max(0.0, 0.1 - flat.dot(ahead)) * ahead;
        const Vec2 heading = flat.norm() > 1e-9 ? Vec2(flat.normalized()) : Vec2::UnitY();
        const double reach = std::sqrt(1 - rise * rise);
        direction = Vec3(reach * heading[0], rise, reach * heading[1]);
      }
      set_point(m, t, j, parent + lengths[j] * direction);
    }
  }
  return change;
}

// Planted feet per frame (cleanup.h).
std::vector<std::array<bool, 2>> planted_feet(const data::Motion& m, double fps) {
  auto planted = eval::foot_contacts(m, fps);
  if (m.frames < 2) return planted;
  for (int t = 0; t < m.frames; ++t) {
    const int a = std::min(t, m.frames - 2);  // the step t -> t + 1 (the last frame: the one before)
    double speed[2];
    bool low[2];
    for (int f = 0; f < 2; ++f) {
      const int toe = eval::kFootToe[f], ankle = eval::kFootAnkle[f];
      speed[f] = (horizontal(m, a + 1, toe) - horizontal(m, a, toe)).norm() * fps;
      low[f] = m.at(t, toe)[1] < eval::kContactToeHeight || m.at(t, ankle)[1] < eval::kContactAnkleHeight;
    }
    for (int f = 0; f < 2; ++f)
      planted[t][f] = planted[t][f] || (low[f] && speed[f] < speed[1 - f] && speed[f] < kMaxSlideSpeed);
  }
  return planted;
}

// Horizontal offset of one foot per frame: pinned contacts and frozen frames are keys; the frames
// between keys interpolate or fade (cleanup.h).
std::vector<Vec2> foot_offsets(const data::Motion& m, const std::vector<std::array<bool, 2>>& contact, int foot,
                               const std::vector<uint8_t>& frozen) {
  const int T = m.frames, toe = eval::kFootToe[foot];
  std::vector<std::optional<Vec2>> key(T);
  for (int t = 0; t < T; ++t)
    if (frozen_at(frozen, t)) key[t] = Vec2::Zero();
  for (int a = 0; a < T;) {
    if (!contact[a][foot] || frozen_at(frozen, a)) {
      ++a;
      continue;
    }
    int b = a;
    while (b + 1 < T && contact[b + 1][foot] && !frozen_at(frozen, b + 1)) ++b;
    const bool left = a > 0 && contact[a - 1][foot];  // and frozen, since the run stopped there
    const bool right = b + 1 < T && contact[b + 1][foot];
    Vec2 mean = Vec2::Zero();
    for (int t = a; t <= b; ++t) mean += horizontal(m, t, toe) / double(b - a + 1);
    for (int t = a; t <= b; ++t) {
      Vec2 anchor = mean;
      if (left && right) {
        const double w = double(t - a + 1) / double(b - a + 2);
        anchor = (1 - w) * horizontal(m, a - 1, toe) + w * horizontal(m, b + 1, toe);
      } else if (left) {
        anchor = horizontal(m, a - 1, toe);
      } else if (right) {
        anchor = horizontal(m, b + 1, toe);
      }
      const Vec2 pin = anchor - horizontal(m, t, toe);
      key[t] = pin.norm() > kMaxFootShift ? Vec2(pin * (kMaxFootShift / pin.norm())) : pin;
    }
    a = b + 1;
  }
  std::vector<Vec2> offset(T, Vec2::Zero());
  int previous = -1;
  for (int t = 0; t < T; ++t) {
    if (key[t]) {
      offset[t] = *key[t];
      previous = t;
      continue;
    }
    int next = t + 1;
    while (next < T && !key[next]) ++next;
    const bool has_next = next < T;
    if (previous >= 0 && has_next && next - previous <= 2 * (kBlendFrames + 1)) {
      const double w = double(t - previous) / double(next - previous);
      offset[t] = (1 - w) * *key[previous] + w * *key[next];
    } else if (previous >= 0 && t - previous <= kBlendFrames) {
      offset[t] = *key[previous] * (1 - double(t - previous) / (kBlendFrames + 1));
    } else if (has_next && next - t <= kBlendFrames) {
      offset[t] = *key[next] * (1 - double(next - t) / (kBlendFrames + 1));
    }
  }
  return offset;
}

// Moves the foot (ankle and toe) of frame t by `shift`, the knee following from the hip. Returns
// false when the leg could not reach the moved ankle.
bool place_foot(data::Motion& m, int t, int foot, const Vec3& shift, const data::Skeleton& s) {
  const Leg& leg = kLegs[foot];
  const Vec3 hip = point(m, t, leg.hip), knee = point(m, t, leg.knee), ankle = point(m, t, leg.ankle);
  const Vec3 foot_bone = point(m, t, eval::kFootToe[foot]) - ankle;
  const LimbPose pose = reach(hip, knee, ankle + shift, (knee - hip).norm(), (ankle - knee).norm(),
                               body_forward(m, t, s));
  set_point(m, t, leg.knee, pose.middle);
  set_point(m, t, leg.ankle, pose.end);
  set_point(m, t, eval::kFootToe[foot], pose.end + foot_bone);
  return pose.reached;
}

// The cleaned frames within kBlendFrames of a frozen one go back towards the network's pose,
// which meets the frozen frames, by the share (distance to it) / (kBlendFrames + 1).
void fade_into_frozen(data::Motion& m, const data::Motion& raw, const std::vector<uint8_t>& frozen) {
  if (frozen.empty()) return;
  for (int t = 0; t < m.frames; ++t) {
    if (frozen[t]) continue;
    int distance = kBlendFrames + 1;
    for (int d = 1; d <= kBlendFrames; ++d)
      if ((t - d >= 0 && frozen[t - d]) || (t + d < m.frames && frozen[t + d])) {
        distance = d;
        break;
      }
    const double cleaned_share = double(distance) / (kBlendFrames + 1);
    for (size_t i = size_t(t) * 3 * m.joints; i < size_t(t + 1) * 3 * m.joints; ++i)
      m.xyz[i] = static_cast<float>(raw.xyz[i] + cleaned_share * (double(m.xyz[i]) - raw.xyz[i]));
  }
}

}  // namespace

std::vector<double> median_bone_lengths(const data::Motion& motion, const std::vector<uint8_t>& frozen) {
  const auto& parents = data::smpl22().parents;
  require(motion.joints == static_cast<int>(parents.size()),
          "median_bone_lengths: the motion has " + std::to_string(motion.joints) + " joints, expected 22 (SMPL)");
  check_frozen(motion, frozen, "median_bone_lengths");
  const bool any_frozen = std::any_of(frozen.begin(), frozen.end(), [](uint8_t f) { return f != 0; });
  std::vector<double> lengths(motion.joints, 0.0);
  for (int j = 0; j < motion.joints; ++j) {
    if (parents[j] < 0) continue;
    std::vector<double> samples;
    for (int t = 0; t < motion.frames; ++t)
      if (!any_frozen || frozen[t]) samples.push_back((point(motion, t, j) - point(motion, t, parents[j])).norm());
    lengths[j] = eval::percentile(samples, 50);
  }
  return lengths;
}

CleanupReport clean_motion(data::Motion& motion, double fps, const std::vector<uint8_t>& frozen,
                           const std::vector<double>& lengths) {
  const data::Skeleton& s = data::smpl22();
  data::check_motion(motion, s, "clean_motion: the motion");
  check_frozen(motion, frozen, "clean_motion");
  require(lengths.empty() || lengths.size() == size_t(motion.joints),
          "clean_motion: " + std::to_string(lengths.size()) + " bone lengths for 22 joints");
  for (double l : lengths)
    require(std::isfinite(l) && l >= 0, "clean_motion: bone lengths must be finite and non-negative");

  const data::Motion raw = motion;
  CleanupReport report;
  report.bone_change = fit_bones(motion, raw, s, lengths.empty() ? median_bone_lengths(motion, frozen) : lengths, frozen);
  const auto contact = planted_feet(motion, fps);
  for (int foot = 0; foot < 2; ++foot) {
    const auto offsets = foot_offsets(motion, contact, foot, frozen);
    for (int t = 0; t < motion.frames; ++t) {
      if (frozen_at(frozen, t)) continue;
      report.locked_frames += contact[t][foot];
      const Vec2& d = offsets[t];
      if (d.isZero()) continue;
      report.foot_shift = std::max(report.foot_shift, d.norm());
      report.out_of_reach += !place_foot(motion, t, foot, Vec3(d[0], 0, d[1]), s);
    }
  }
  fade_into_frozen(motion, raw, frozen);
  return report;
}

}  // namespace coamd::generate
