#include "data/animator.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "data/skeleton.h"
#include "runtime/error.h"

namespace coamd::data {
namespace {

constexpr int J = 22;
constexpr double kPi = 3.14159265358979323846;
constexpr double kFps = 20.0;
constexpr double kGravity = 9.81;
constexpr double kBlendHalf = 0.2;  // cross-fade of 0.4 s between consecutive actions
constexpr int kAnkle[2] = {7, 8}, kToe[2] = {10, 11}, kHip[2] = {1, 2}, kKnee[2] = {4, 5};

struct V3 {
  double x = 0, y = 0, z = 0;
};
V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
V3 operator*(double s, V3 a) { return {s * a.x, s * a.y, s * a.z}; }
double dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
double norm(V3 a) { return std::sqrt(dot(a, a)); }

struct Quat {
  double w = 1, x = 0, y = 0, z = 0;
};
Quat operator*(Quat a, Quat b) {
  return {a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z, a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
          a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x, a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w};
}
V3 rotate(Quat q, V3 v) {
  const Quat r = q * Quat{0, v.x, v.y, v.z} * Quat{q.w, -q.x, -q.y, -q.z};
  return {r.x, r.y, r.z};
}
Quat axis_angle(int axis, double angle) {
  const double s = std::sin(angle / 2), c = std::cos(angle / 2);
  return axis == 0 ? Quat{c, s, 0, 0} : axis == 1 ? Quat{c, 0, s, 0} : Quat{c, 0, 0, s};
}
Quat normalized(Quat q) {
  const double n = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
  return {q.w / n, q.x / n, q.y / n, q.z / n};
}
// Normalised linear interpolation along the shorter arc: enough for the small angles blended here.
Quat nlerp(Quat a, Quat b, double t) {
  const double sign = a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z < 0 ? -1.0 : 1.0;
  return normalized({(1 - t) * a.w + t * sign * b.w, (1 - t) * a.x + t * sign * b.x,
                     (1 - t) * a.y + t * sign * b.y, (1 - t) * a.z + t * sign * b.z});
}

double smoothstep(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * (3 - 2 * u);
}
double lerp(double a, double b, double t) { return a + (b - a) * t; }
// Cubic Hermite from p0 to p1 with end tangents m0, m1 (per unit of u).
double hermite(double p0, double p1, double m0, double m1, double u) {
  const double u2 = u * u, u3 = u2 * u;
  return (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1;
}

// Local joint rotations as angles about x (flexion: forward for limbs hanging down, forward bend for
// the spine), z (sideways) and y (twist / yaw), applied as Ry * Rz * Rx.
using Angles = std::array<std::array<double, 3>, J>;
enum Axis { X = 0, Y = 1, Z = 2 };

Quat euler(const std::array<double, 3>& a) {
  return axis_angle(1, a[Y]) * axis_angle(2, a[Z]) * axis_angle(0, a[X]);
}

// Everything an action says about one instant.
struct Pose {
  Angles a{};
  double lift = 0;                     // height of the lowest foot above the floor (flight)
  double dip = 0;                      // <= 0: the pelvis lowered further, taken up by planted legs
  std::array<bool, 2> contact{true, true};  // feet that should be planted when they reach the floor
  std::array<double, 2> flat{1, 1};    // weight of a level foot (world orientation) over the ankle's
  bool flight_velocity_set = false;    // in flight: move with this body-frame velocity, else keep
  double flight_vx = 0, flight_vz = 0; // the velocity of the last frames
};

Pose blend(const Pose& p, const Pose& q, double w) {
  Pose r = w < 0.5 ? p : q;
  for (int j = 0; j < J; ++j)
    for (int k = 0; k < 3; ++k) r.a[j][k] = lerp(p.a[j][k], q.a[j][k], w);
  r.lift = lerp(p.lift, q.lift, w);
  r.dip = lerp(p.dip, q.dip, w);
  for (int f = 0; f < 2; ++f) r.flat[f] = lerp(p.flat[f], q.flat[f], w);
  return r;
}

// --- pose helpers: side-aware limb setters (left = +1 mirrors to right = -1 on z and y) ---------
double side_sign(int limb) { return limb == 0 ? 1.0 : -1.0; }

void set_arm(Angles& a, int limb, double flex, double abduct, double yaw_out, double elbow) {
  const double s = side_sign(limb);
  a[16 + limb] = {-flex, s * yaw_out, s * abduct};
  a[18 + limb] = {-elbow, 0, 0};
}
void set_leg(Angles& a, int limb, double flex, double abduct, double knee) {
  a[kHip[limb]] = {-flex, 0, side_sign(limb) * abduct};
  a[kKnee[limb]] = {knee, 0, 0};
}
// Forward bend and twist (towards the subject's left) spread over the three spine joints.
void set_spine(Angles& a, double bend, double twist = 0, double side_bend = 0) {
  const int spine[3] = {3, 6, 9};
  const double share[3] = {0.4, 0.35, 0.25};
  for (int i = 0; i < 3; ++i) a[spine[i]] = {bend * share[i], twist * share[i], side_bend * share[i]};
}

Angles stand_pose() {
  Angles a{};
  for (int limb = 0; limb < 2; ++limb) {
    set_leg(a, limb, 0.02, 0.0, 0.04);
    set_arm(a, limb, 0.0, 0.10, 0.0, 0.2);
  }
  return a;
}

// Piecewise cubic keyframes with finite-difference tangents (zero at the ends and at repeated keys),
// clamped outside the first and last key.
class Track {
 public:
  // Times must increase; a key that would not is moved just after the previous one.
  void key(double t, const Angles& a) {
    if (!keys_.empty()) t = std::max(t, keys_.back().first + 1e-3);
    keys_.push_back({t, a});
  }
  double end() const { return keys_.empty() ? 0 : keys_.back().first; }
  Angles eval(double t) const {
    if (t <= keys_.front().first) return keys_.front().second;
    if (t >= keys_.back().first) return keys_.back().second;
    size_t k = 0;
    while (keys_[k + 1].first <= t) ++k;
    const double t0 = keys_[k].first, t1 = keys_[k + 1].first, h = t1 - t0;
    const double u = (t - t0) / h;
    Angles r{};
    for (int j = 0; j < J; ++j)
      for (int c = 0; c < 3; ++c) {
        const double p0 = keys_[k].second[j][c], p1 = keys_[k + 1].second[j][c];
        r[j][c] = hermite(p0, p1, tangent(k, j, c) * h, tangent(k + 1, j, c) * h, u);
      }
    return r;
  }

 private:
  double tangent(size_t k, int j, int c) const {
    if (k == 0 || k + 1 == keys_.size()) return 0;
    const double before = keys_[k].second[j][c] - keys_[k - 1].second[j][c];
    const double after = keys_[k + 1].second[j][c] - keys_[k].second[j][c];
    if (before * after <= 0) return 0;  // extremum or hold: no overshoot
    return (keys_[k + 1].second[j][c] - keys_[k - 1].second[j][c]) /
           (keys_[k + 1].first - keys_[k - 1].first);
  }
  std::vector<std::pair<double, Angles>> keys_;
};

// A locomotion action's gait (blended field by field between consecutive actions). Lengths in
// metres, angles in radians, times in seconds.
struct GaitParams {
  double speed = 0;        // m/s along `dir`
  double dir = 0;          // in the body frame: 0 ahead, pi back, +pi/2 to the subject's left
  double cadence = 1;      // strides (a step of each foot) per second
  double duty = 0.6;       // share of a stride that a foot is planted
  double width = 1;        // step width as a share of the standing stance
  double clearance = 0.1;  // lift of the swing ankle above the line between its footprints
  double lift_early = 0.4; // 0..1: how early in the swing the lift peaks (u = 0.5 .. 0.29)
  double heel_pitch = 0.3; // foot pitch at the strike (> 0: toe up, rolling from the heel)
  double toe_pitch = -0.6; // foot pitch at toe-off (< 0: heel up, pushing off from the toe)
  double push_rate = 5;    // rad/s: the fastest the foot pitches at toe-off
  double push_ease = 0;    // 0..1: how much of its angular acceleration the foot sheds by toe-off
  double bob = 0.03;       // pelvis rise at mid-stance over double support (< 0: lowest in stance)
  double sway = 0.02;      // pelvis shift towards the stance foot
  double pelvis_yaw = 0.05, crouch = 0.02, lean = 0.04, twist = 0.06;
  double arm = 0.3, elbow = 0.3, elbow_swing = 0.15, arm_out = 0.05;
  // Longest hip-to-ankle distance as a share of the leg's length: a knee kept off full extension
  // (about 28 degrees at 0.97), where the IK's knee would swing fast for a small change of reach.
  double extension = 0.97;
};

GaitParams blend(const GaitParams& a, const GaitParams& b, double w) {
  GaitParams r;
  r.speed = lerp(a.speed, b.speed, w);
  // Directions blend as the velocity they give, so walk-forward to walk-back passes through zero.
  r.dir = w < 0.5 ? a.dir : b.dir;
  if (std::abs(a.dir - b.dir) > 1e-9) {
    const double x = lerp(a.speed * std::sin(a.dir), b.speed * std::sin(b.dir), w);
    const double z = lerp(a.speed * std::cos(a.dir), b.speed * std::cos(b.dir), w);
    r.speed = std::hypot(x, z);
    if (r.speed > 1e-9) r.dir = std::atan2(x, z);
  }
  r.cadence = lerp(a.cadence, b.cadence, w);
  r.duty = lerp(a.duty, b.duty, w);
  r.width = lerp(a.width, b.width, w);
  r.clearance = lerp(a.clearance, b.clearance, w);
  r.lift_early = lerp(a.lift_early, b.lift_early, w);
  r.heel_pitch = lerp(a.heel_pitch, b.heel_pitch, w);
  r.toe_pitch = lerp(a.toe_pitch, b.toe_pitch, w);
  r.push_rate = lerp(a.push_rate, b.push_rate, w);
  r.push_ease = lerp(a.push_ease, b.push_ease, w);
  r.bob = lerp(a.bob, b.bob, w);
  r.sway = lerp(a.sway, b.sway, w);
  r.pelvis_yaw = lerp(a.pelvis_yaw, b.pelvis_yaw, w);
  r.crouch = lerp(a.crouch, b.crouch, w);
  r.lean = lerp(a.lean, b.lean, w);
  r.twist = lerp(a.twist, b.twist, w);
  r.arm = lerp(a.arm, b.arm, w);
  r.elbow = lerp(a.elbow, b.elbow, w);
  r.elbow_swing = lerp(a.elbow_swing, b.elbow_swing, w);
  r.arm_out = lerp(a.arm_out, b.arm_out, w);
  r.extension = lerp(a.extension, b.extension, w);
  return r;
}

// How one subject moves, the same in every action of a clip: scales of the gait's amplitudes.
struct Style {
  double arm = 1, elbow = 1, arm_out = 0, bob = 1, lean = 0, clearance = 1, roll = 1, pelvis = 1;
  double cadence = 1, stride = 1;
};

struct Flight {
  double t0, t1, vz;  // both feet off the floor in [t0, t1], forward velocity vz
  double begin, end;  // the whole jump: from the crouch to the end of the recovery
  double push, land;  // the push-off before t0 and the landing's absorption after t1
  double distance, height;
};

// Heading change of a locomotion action: none, a constant rate, or a smooth sin^2 bump over a
// window of the action (a turn's slope: short windows turn sharply).
enum class Heading { none, constant, bump };

// An action instance made concrete: a gait or a keyframe track, plus flights, a lifted foot and a
// heading profile.
struct Plan {
  ActionInstance action;
  bool is_gait = false;
  bool is_jump = false;  // both feet take off and land together: solved like a gait
  GaitParams gait;
  double steps_end = 1e9;  // a gait stops stepping this long after its start (side step)
  Track track;
  std::vector<Flight> flights;
  int lifted = -1;  // foot kept off the floor in [lifted_t0, lifted_t1]
  double lifted_t0 = 0, lifted_t1 = 0;
  Heading heading = Heading::none;
  double heading_total = 0, heading_t0 = 0, heading_t1 = 0;  // the bump's window
  // A one-shot action longer than it needs plays for `active` seconds from `shift`, standing
  // before and after.
  double shift = 0, active = 0;
};

// rad/s at `tau` seconds into the plan, > 0 towards the subject's left.
double heading_rate(const Plan& plan, double tau) {
  if (plan.heading == Heading::constant) return plan.heading_total / plan.action.duration;
  if (plan.heading != Heading::bump || tau <= plan.heading_t0 || tau >= plan.heading_t1) return 0;
  const double len = plan.heading_t1 - plan.heading_t0, s = std::sin(kPi * (tau - plan.heading_t0) / len);
  return plan.heading_total * 2 / len * s * s;
}

Pose eval_plan(const Plan& plan, double tau) {
  // A gait stands here: its steps come from the locomotion solver, which hands over standing.
  Pose p;
  if (plan.is_gait) {
    p.a = stand_pose();
    return p;
  }
  tau -= plan.shift;
  p.a = plan.track.eval(tau);
  if (plan.lifted >= 0 && tau > plan.lifted_t0 && tau < plan.lifted_t1) {
    p.contact[plan.lifted] = false;
    p.flat[plan.lifted] = 0.5;
  }
  for (const Flight& f : plan.flights) {
    const double tf = f.t1 - f.t0, rise = kGravity * tf / 2;  // vertical speed at take-off
    // The push accelerates the pelvis to the take-off speed and the landing brings it to rest
    // (dips of cubics, zero at both ends): the legs' keyframes alone come to rest at the take-off
    // and the touchdown, and the flight would start and end with a jump of the pelvis's velocity.
    if (tau > f.t0 - f.push && tau <= f.t0) {
      const double s = (tau - (f.t0 - f.push)) / f.push;
      p.dip = rise * f.push * s * s * (s - 1);
    }
    if (tau >= f.t1 && tau < f.t1 + f.land) {
      const double s = (tau - f.t1) / f.land;
      p.dip = -rise * f.land * s * (1 - s) * (1 - s);
    }
    if (tau <= f.t0 || tau >= f.t1) continue;
    const double v = (tau - f.t0) / tf;
    p.contact = {false, false};
    p.lift = kGravity * tf * tf / 8 * 4 * v * (1 - v);
    p.flight_velocity_set = true;
    p.flight_vz = f.vz;
  }
  return p;
}

// --- the action library -----------------------------------------------------------------------
int limb_of(Side side) { return side == Side::right ? 1 : 0; }
std::vector<int> limbs_of(Side side) {
  if (side == Side::both) return {0, 1};
  return {limb_of(side)};
}

// A forward walk. Its speed grows with vary[0] (the captions' "slowly" / "quickly") through both
// cadence and step length; Bandai-2 walks: 99-139 steps/min, steps of 0.38-0.79 m (p5-p95).
GaitParams walk_params(const std::array<double, 8>& v, const Style& style) {
  GaitParams g;
  g.cadence = (0.84 + 0.24 * v[0]) * style.cadence;
  g.speed = 2 * g.cadence * (0.50 + 0.20 * v[0] + 0.06 * (v[1] - 0.5)) * style.stride;
  g.duty = 0.57 - 0.04 * v[0];
  g.width = 0.75;
  g.clearance = (0.055 + 0.03 * v[2]) * style.clearance;
  // The lift peaks early, as the heel rises after toe-off: peaking nearer mid-swing (lift_early
  // 0.4) the knee flexed and extended fast (walk frames with a knee over Bandai-2's acceleration
  // p99.9, seed 5, 2000 clips: 3.1 % at 0.4, 1.2 % here; 1.0 gave 0.8 % but flicked the toe of a
  // turning swing foot in one frame, SynthGait seed 53).
  g.lift_early = 0.8;
  g.heel_pitch = 0.3 * style.roll;
  g.toe_pitch = -0.65 * style.roll;
  // The heel rises at up to 7 rad/s (was 5): the knee flexes on the toe before the foot leaves
  // the floor instead of in the swing's first frame (seed 5, 2000 clips, with the bob and the
  // extension below: walk frames with a knee over Bandai-2's acceleration p99.9 2.2 % at 5 rad/s,
  // 1.0 % here, 0.8 % at 8, which put an earlier walk's toe 1 cm under the floor).
  g.push_rate = 7;
  // The pelvis rises and falls about 5 cm a stride (Bandai-2 walks: 2.4-5.1-8.4 cm, p10-p50-p90,
  // between strikes of the left foot; 0.05 gave 9.2 cm) and the planted leg reaches 0.985 of its
  // length: the leading leg strikes nearly straight (knee 28 degrees by eval/kinematics' contact
  // rule, Bandai-2 28; 46 with 0.05 and 0.97, where the pelvis sank below the legs' reach at
  // every double support) and bends as it takes the weight.
  g.bob = 0.025 * style.bob;
  g.extension = 0.985;
  g.sway = 0.02;
  g.pelvis_yaw = 0.06 * style.pelvis;
  g.crouch = 0.015;
  g.lean = 0.03 + style.lean;
  g.twist = 0.06 * style.pelvis;
  g.arm = (0.2 + 0.25 * v[3]) * style.arm;
  g.elbow = 0.3 * style.elbow;
  g.elbow_swing = 0.15 * style.elbow;
  g.arm_out = style.arm_out;
  return g;
}

// Keyframes of the jump family: crouch, take-off, flight, landing, recovery, centred in its slot.
void add_jump(Plan& plan, double slot0, double slot, double height, double distance, int stance_only) {
  const Angles stand = stand_pose();
  // A hop's push and landing take at least three frames each (faster, the knee moves in one).
  double crouch = stance_only >= 0 ? 0.2 : 0.35, recover = stance_only >= 0 ? 0.2 : 0.3;
  const double push = stance_only >= 0 ? 0.14 : 0.12, land = stance_only >= 0 ? 0.18 : 0.25;
  // A hop's slot too short for the whole hop shortens the crouch (to 0.15 s), then the recovery
  // (to 0.15 s), then the flight (a lower hop), never the push or the landing: a flight of five
  // frames or fewer leaves the floor or lands in a one-frame jump of the feet.
  if (stance_only >= 0) {
    const double spare = slot - push - land - std::sqrt(8 * height / kGravity);
    crouch = std::clamp(spare - recover, 0.15, crouch);
    recover = std::clamp(spare - crouch, 0.15, recover);
  }
  const double rest = crouch + push + land + recover;
  if (stance_only >= 0) height = std::min(height, kGravity * std::pow(std::max(0.04, slot - rest), 2) / 8);
  const double tf = std::sqrt(8 * height / kGravity);
  const double total = rest + tf;
  const double t0 = slot0 + std::max(0.0, (slot - total) / 2);
  Angles base = plan.track.end() > 0 ? plan.track.eval(plan.track.end()) : stand;
  auto legs = [&](double hip, double knee, double arm_flex) {
    Angles a = base;
    for (int f = 0; f < 2; ++f) {
      if (f == 1 - stance_only && stance_only >= 0) continue;  // the raised leg of a hop stays
      set_leg(a, f, hip, 0.02, knee);
    }
    // Both-feet jumps swing the arms and bend the trunk with the hips; a hop's push and landing
    // are too short for that (the bend would flick the hands in a frame).
    if (stance_only < 0) {
      for (int f = 0; f < 2; ++f) set_arm(a, f, arm_flex, 0.15, 0, 0.4);
      set_spine(a, 0.5 * hip);
    }
    return a;
  };
  const double depth = stance_only >= 0 ? 0.5 : 1.0;
  plan.track.key(t0, base);
  plan.track.key(t0 + crouch, legs(0.7 * depth, 1.2 * depth, -0.7));
  plan.track.key(t0 + crouch + push, legs(0.05, 0.05, 2.0));
  plan.track.key(t0 + crouch + push + tf / 2, legs(0.3 * depth, 0.5 * depth, 1.8));
  plan.track.key(t0 + crouch + push + tf, legs(0.1, 0.15, 1.0));
  plan.track.key(t0 + crouch + push + tf + land, legs(0.55 * depth, 0.95 * depth, 0.4));
  plan.track.key(t0 + total, base);
  plan.flights.push_back({t0 + crouch + push, t0 + crouch + push + tf, distance / tf, t0, t0 + total, push, land,
                          distance, height});
}

// The longest a one-shot action plays (locomotion goes on for its whole segment).
double max_duration(SynthAction kind) {
  switch (kind) {
    case SynthAction::jump: case SynthAction::jump_forward: case SynthAction::squat:
    case SynthAction::stretch: case SynthAction::pick_up: return 4.5;
    case SynthAction::sit_stand: return 6.0;
    case SynthAction::kick: case SynthAction::clap: case SynthAction::bow: return 3.5;
    case SynthAction::hop: case SynthAction::punch: case SynthAction::wave: case SynthAction::raise: return 4.0;
    case SynthAction::throw_: return 2.5;
    default: return 1e9;
  }
}

double min_duration(SynthAction kind) {
  switch (kind) {
    case SynthAction::sit_stand: return 3.0;
    case SynthAction::pick_up: return 2.0;
    case SynthAction::stretch: return 1.8;
    // A hop raises its leg for 0.4 s, hops for at least 0.9 s (a flight of at least 0.27 s: a
    // shorter one lands in a one-frame drop of the feet) and puts the leg down in 0.3 s.
    case SynthAction::hop: return 1.6;
    case SynthAction::turn: case SynthAction::spin:
    case SynthAction::wave: case SynthAction::clap: return 1.5;
    default: return 1.4;
  }
}

Plan make_plan(const ActionInstance& action, const Style& style) {
  Plan plan;
  plan.action = action;
  const auto& v = action.vary;
  plan.active = std::min(action.duration, max_duration(action.kind));
  plan.shift = (action.duration - plan.active) * v[6];
  const double d = plan.active;
  const Angles stand = stand_pose();
  const double turn_sign = action.side == Side::right ? -1.0 : 1.0;
  auto gait = [&](const GaitParams& g) {
    plan.is_gait = true;
    plan.gait = g;
  };
  // A smooth turn of `total` radians over a window of the action (its slope from vary[3]).
  auto turn_by = [&](double total, double min_share) {
    plan.heading = Heading::bump;
    plan.heading_total = total;
    const double len = action.duration * (min_share + (1 - min_share) * v[3]);
    plan.heading_t0 = (action.duration - len) * v[2];
    plan.heading_t1 = plan.heading_t0 + len;
  };
  // A one-shot action: stand, the key poses at the given times, stand again.
  auto keys = [&](std::initializer_list<std::pair<double, Angles>> list) {
    plan.track.key(0, stand);
    for (const auto& [t, a] : list) plan.track.key(t, a);
    plan.track.key(d, stand);
  };
  switch (action.kind) {
    case SynthAction::walk_forward: gait(walk_params(v, style)); break;
    case SynthAction::walk_backward: {
      GaitParams g = walk_params(v, style);
      g.dir = kPi;
      g.cadence *= 0.95;
      g.speed = 2 * g.cadence * (0.30 + 0.12 * v[0]) * style.stride;
      g.heel_pitch = -0.15 * style.roll;  // the toes land first and the heel leaves last
      g.toe_pitch = 0.25 * style.roll;
      g.clearance *= 0.7;
      g.arm *= 0.4;
      g.lean = -0.02;
      gait(g);
      break;
    }
    case SynthAction::walk_sideways:
    case SynthAction::side_step: {
      GaitParams g = walk_params(v, style);
      g.dir = turn_sign * kPi / 2;
      g.speed = 2 * g.cadence * (0.18 + 0.1 * v[0]) * style.stride;
      g.width = 1;
      g.heel_pitch = 0.05;
      g.toe_pitch = -0.15;
      g.clearance *= 0.6;
      g.arm = 0.05;
      g.pelvis_yaw *= 0.3;
      g.twist *= 0.3;
      g.lean = 0.02;
      if (action.kind == SynthAction::side_step)
        plan.steps_end = std::max(0.6, std::min(d - 0.9, (1 + (v[3] > 0.5)) / g.cadence + 0.3));
      gait(g);
      break;
    }
    case SynthAction::walk_circle: {
      GaitParams g = walk_params(v, style);
      g.speed *= 0.85;
      gait(g);
      plan.heading = Heading::constant;
      plan.heading_total = turn_sign * 2 * kPi * (0.6 + 0.5 * v[4]);
      break;
    }
    case SynthAction::turn: {
      GaitParams g = walk_params(v, style);
      if (v[5] < 0.35) {  // turning on the spot
        g.speed = 2 * g.cadence * 0.08;
        g.bob *= 0.8;  // a small step still rises and falls (0.4: turn right's pelvis jerk 0.62x real)
      }
      gait(g);
      turn_by(turn_sign * (kPi / 2 + kPi / 2 * v[4]), 0.55);
      break;
    }
    case SynthAction::spin: {
      GaitParams g = walk_params(v, style);
      // Small quick steps around: little bob and pelvis rotation of their own.
      g.cadence = (1.3 + 0.3 * v[0]) * style.cadence;
      g.speed = 2 * g.cadence * 0.05;
      g.bob *= 0.25;
      g.pelvis_yaw *= 0.3;
      g.twist *= 0.3;
      g.duty = 0.6;
      g.clearance = 0.03;
      g.lift_early = 0;
      g.heel_pitch = 0.05;
      g.toe_pitch = -0.1;
      g.extension = 0.97;  // a walk's 0.985 snapped the knees of these quick steps in a frame
      g.arm = 0.1;
      gait(g);
      turn_by(turn_sign * 2 * kPi * (0.9 + 0.2 * v[4]), 0.9);
      break;
    }
    case SynthAction::jog:
    case SynthAction::run: {
      // Bandai-2 runs: 136-162 steps/min, steps of 0.54-1.48 m, the ankle up to 0.21-0.53 m.
      const bool run = action.kind == SynthAction::run;
      GaitParams g;
      g.cadence = (run ? 1.16 + 0.18 * v[0] : 1.12 + 0.15 * v[0]) * style.cadence;
      g.speed = 2 * g.cadence * (run ? 0.85 + 0.45 * v[0] : 0.6 + 0.25 * v[0]) * style.stride;
      g.duty = run ? 0.26 : 0.33;
      g.width = 0.6;
      // The push-off raises the heel behind the body and the swing adds a lift. A run pushes off
      // further onto its toe (-0.6 rad, was -0.45), so that its knee flexes before the foot leaves
      // the floor rather than in the swing's first two frames, which lets the swing lift 0.05-0.13 m
      // (was 0.03-0.054) without the knee accelerating beyond motion capture. Seed 5, 2000 clips,
      // with the push's ease and the bob below: run frames with a joint over Bandai-2's
      // acceleration p99.9 2.4 % -> 0.7 % (Bandai-2 0.8 %), swing ankle peak p5-p50-p95
      // 0.21-0.23-0.25 m -> 0.21-0.24-0.29 (Bandai-2 0.21-0.34-0.53). A lift of 0.1-0.2 m peaked
      // at 0.25-0.30-0.36 m, but its first frame raised the ankle leaving toe-off past SynthGait's
      // 4 m/s (Bandai-2's contact changes: at most 3.9).
      g.clearance = (run ? 0.05 + 0.08 * v[2] : 0.024 + 0.012 * v[2]) * style.clearance;
      g.lift_early = 1.0;
      g.heel_pitch = 0.1 * style.roll;
      g.toe_pitch = (run ? -0.6 : -0.4) * style.roll;
      // The heel lifts fast enough for the ankle to rise with the pelvis instead of falling behind
      // it (at a walk's 5 rad/s a fast run's leg left toe-off stretched to the IK's reach, its knee
      // held at the soft reach's bend for three frames and then flexed in two), and turns with 15 %
      // of its angular acceleration left at toe-off, so that the swing does not start with the
      // ankle whipping forward (at 10 rad/s with all of it, fast runs' ankles left toe-off at
      // 4.1 m/s, over SynthGait's bound from Bandai-2's contact changes; with 30 % left, run frames
      // over the real p99.9 1.1 % instead of 0.7). A run's pelvis rises and falls 8.1 cm a stride
      // (p50; Bandai-2 11.6; -0.055 gave 9.7 cm and 1.2 % of frames over the p99.9).
      g.push_rate = 12;
      g.push_ease = 0.85;
      g.bob = (run ? -0.045 : -0.04) * style.bob;
      // Planted legs reach at most 0.93 of their length (knee bent 43 degrees or more at the strike
      // and toe-off): from straighter, the knee snaps from extending to flexing at each contact
      // change (knee accelerations over Bandai-2's p99.9 in 17 % of run frames at 0.99, 9 % here).
      g.extension = 0.93;
      g.sway = 0.01;
      g.pelvis_yaw = 0.08 * style.pelvis;
      g.crouch = run ? 0.05 : 0.04;
      g.lean = (run ? 0.12 : 0.07) + style.lean;
      g.twist = 0.1 * style.pelvis;
      g.arm = (run ? 0.6 : 0.45) * style.arm;
      g.elbow = (run ? 1.4 : 1.3) * style.elbow;
      g.elbow_swing = 0.2 * style.elbow;
      g.arm_out = style.arm_out;
      gait(g);
      break;
    }
    case SynthAction::jump:
    case SynthAction::jump_forward: {
      const int n = std::clamp(static_cast<int>(d / 1.5), 1, 3);
      const double height = 0.12 + 0.18 * v[1];
      const double distance = action.kind == SynthAction::jump ? 0.0 : 0.35 + 0.5 * v[2];
      plan.track.key(0, stand);
      // Flight time is fixed by the height; a short slot gets a lower jump.
      const double slot = d / n;
      const double h = std::min(height, kGravity * std::pow(std::max(0.2, slot - 1.05), 2) / 8);
      for (int i = 0; i < n; ++i) add_jump(plan, i * slot, slot, h, distance, -1);
      plan.track.key(d, stand);
      plan.is_jump = true;
      break;
    }
    case SynthAction::hop: {
      const int stance = limb_of(action.side), raised = 1 - stance;
      Angles up = stand;
      set_leg(up, raised, 0.4 + 0.3 * v[2], 0.05, 1.2 + 0.4 * v[3]);
      set_arm(up, 0, 0.2, 0.4, 0, 0.5);
      set_arm(up, 1, 0.2, 0.4, 0, 0.5);
      plan.track.key(0, stand);
      plan.track.key(0.4, up);
      // Hops of up to 0.98 s each; the raised foot is down again 0.25 s before the end (0.05 s
      // in the shortest hops), so the next action (a gait solved from both feet planted) takes
      // over a standing body.
      const double tail = std::clamp(d - 1.4, 0.3, 0.7);
      const int n = std::max(1, static_cast<int>((d - 0.4 - tail) / 1.0));
      const double slot = (d - 0.4 - tail) / n;
      const double height = 0.09 + 0.05 * v[1];  // flights of 0.27-0.34 s
      for (int i = 0; i < n; ++i) add_jump(plan, 0.4 + i * slot, slot, height, 0.3 * v[4], stance);
      plan.track.key(d - tail, up);
      plan.track.key(d - tail + 0.45 * tail / 0.7, stand);
      plan.track.key(d, stand);
      plan.lifted = raised;
      plan.lifted_t0 = 0.1;
      plan.lifted_t1 = d - tail + 0.4 * tail / 0.7;
      break;
    }
    case SynthAction::squat: {
      const int n = std::clamp(1 + static_cast<int>(v[3] * d / 2.2), 1, 3);
      const double depth = 0.7 + 0.3 * v[1], slot = d / n;
      Angles low = stand;
      for (int f = 0; f < 2; ++f) {
        set_leg(low, f, 1.6 * depth, 0.08, 2.1 * depth);
        set_arm(low, f, 1.3 * (v[2] > 0.4), 0.15, 0, 0.3);
      }
      set_spine(low, 0.5 * depth);
      plan.track.key(0, stand);
      for (int i = 0; i < n; ++i) {
        plan.track.key(i * slot + 0.4 * slot, low);
        plan.track.key(i * slot + 0.6 * slot, low);
        plan.track.key((i + 1) * slot, stand);
      }
      break;
    }
    case SynthAction::sit_stand: {
      Angles descend = stand, seated = stand, rise = stand;
      for (int f = 0; f < 2; ++f) {
        set_leg(descend, f, 0.9, 0.05, 1.0);
        set_leg(seated, f, 1.5, 0.06, 1.55);
        set_leg(rise, f, 1.35, 0.06, 1.5);
        set_arm(seated, f, 0.3, 0.1, 0, 0.9);
      }
      set_spine(descend, 0.35);
      set_spine(seated, 0.08 + 0.1 * v[1]);
      set_spine(rise, 0.6);
      const double down = 0.28 * d, hold = 0.5 * d;
      keys({{0.55 * down, descend}, {down, seated}, {hold, seated}, {hold + 0.12 * d, rise}});
      break;
    }
    case SynthAction::kick: {
      const int leg = limb_of(action.side);
      const int n = (v[3] > 0.6 && d > 2.6) ? 2 : 1;
      const double slot = d / n, t_kick = 1.1;
      Angles guard = stand, chamber, extend;
      for (int f = 0; f < 2; ++f) set_arm(guard, f, 0.5, 0.2, 0, 1.6);
      chamber = guard;
      set_leg(chamber, leg, 1.0 + 0.3 * v[1], 0.05, 1.6);
      extend = guard;
      set_leg(extend, leg, 1.2 + 0.4 * v[1], 0.05, 0.15);
      set_spine(extend, -0.15);
      plan.track.key(0, stand);
      for (int i = 0; i < n; ++i) {
        const double t0 = i * slot + std::max(0.0, (slot - t_kick) / 2);
        plan.track.key(t0 + 0.05, guard);
        plan.track.key(t0 + 0.35, chamber);
        plan.track.key(t0 + 0.55, extend);
        plan.track.key(t0 + 0.75, chamber);
        plan.track.key(t0 + 1.1, guard);
      }
      plan.track.key(d, stand);
      plan.lifted = leg;
      plan.lifted_t0 = std::max(0.0, (slot - t_kick) / 2) + 0.2;
      plan.lifted_t1 = d - std::max(0.0, (slot - t_kick) / 2) - 0.2;
      break;
    }
    case SynthAction::punch: {
      Angles guard = stand;
      for (int f = 0; f < 2; ++f) set_arm(guard, f, 0.9, 0.25, 0, 2.1);
      set_spine(guard, 0.1);
      // As many punches as fit at 0.35 s or more each (a key past the end would snap to it, and
      // shorter ones would jump at 20 fps).
      const int n = std::max(1, std::min(2 + static_cast<int>(3 * v[3]), static_cast<int>((d - 0.7) / 0.35)));
      const double t0 = 0.35, each = std::max(0.35, (d - 0.7) / n);
      plan.track.key(0, stand);
      plan.track.key(t0, guard);
      for (int i = 0; i < n; ++i) {
        const int arm = action.side == Side::both ? i % 2 : limb_of(action.side);
        Angles hit = guard;
        set_arm(hit, arm, 1.5, 0.05, -0.25, 0.1);
        set_spine(hit, 0.1, side_sign(1 - arm) * 0.3);
        plan.track.key(t0 + i * each + 0.4 * each, hit);
        plan.track.key(t0 + (i + 1) * each, guard);
      }
      plan.track.key(d, stand);
      break;
    }
    case SynthAction::wave: {
      const double abduct = 2.3 + 0.3 * v[1], swing = 0.25 + 0.15 * v[2], hz = 1.5 + v[0];
      const int n = std::max(1, static_cast<int>((d - 0.9) * hz));
      auto pose = [&](double offset) {
        Angles a = stand;
        for (int arm : limbs_of(action.side)) set_arm(a, arm, 0.1, abduct + offset, 0, 0.4);
        return a;
      };
      plan.track.key(0, stand);
      plan.track.key(0.4, pose(0));
      // An odd number of extremes (at least 3) half a cycle apart, the first and last inwards: the
      // raised arm arrives and leaves at rest (a swing outwards first would follow the raise at
      // full speed and turn within two frames, a one-frame spike of the hand in fast waves).
      const int extremes = std::max(3, 2 * n - 1);
      const double half = (d - 0.85) / (extremes + 1);
      for (int k = 0; k < extremes; ++k) plan.track.key(0.4 + (k + 1) * half, pose(k % 2 ? swing : -swing));
      plan.track.key(d - 0.45, pose(0));
      plan.track.key(d, stand);
      break;
    }
    case SynthAction::raise: {
      Angles up = stand;
      for (int arm : limbs_of(action.side)) set_arm(up, arm, 2.7 + 0.3 * v[1], 0.15, 0, 0.1);
      const double rise = std::min(0.5 + 0.3 * v[0], 0.35 * d);
      keys({{rise, up}, {d - rise, up}});
      break;
    }
    case SynthAction::clap: {
      const double flex = 1.1 + 0.4 * v[1], hz = 2 + v[0];
      const int n = std::max(2, std::min(2 + static_cast<int>(4 * v[3]), static_cast<int>((d - 1) * hz)));
      auto pose = [&](double inward) {
        Angles a = stand;
        for (int arm = 0; arm < 2; ++arm) set_arm(a, arm, flex, 0.1, -inward, 0.7);
        return a;
      };
      plan.track.key(0, stand);
      plan.track.key(0.45, pose(0));
      const double each = (d - 1.0) / n;
      for (int i = 0; i < n; ++i) {
        plan.track.key(0.5 + (i + 0.5) * each, pose(0.38));
        plan.track.key(0.5 + (i + 1) * each, pose(0));
      }
      plan.track.key(d, stand);
      break;
    }
    case SynthAction::bow: {
      const double bend = 0.5 + 0.6 * v[1];
      Angles low = stand;
      set_spine(low, bend);
      low[12] = {0.2, 0, 0};
      for (int f = 0; f < 2; ++f) set_arm(low, f, 0.9 * bend, 0.08, 0, 0.15);
      const double down = std::min(0.6 + 0.4 * v[0], 0.35 * d);
      keys({{down, low}, {d - down, low}});
      break;
    }
    case SynthAction::stretch: {
      Angles up = stand, out = stand;
      for (int f = 0; f < 2; ++f) {
        set_arm(up, f, 2.9, 0.1, 0, 0.1);
        set_arm(out, f, 0.1, 1.5, 0, 0.05);
      }
      set_spine(up, -0.15);
      if (v[2] > 0.5)
        keys({{0.3 * d, up}, {0.5 * d, up}, {0.7 * d, out}, {0.8 * d, out}});
      else
        keys({{0.35 * d, up}, {0.7 * d, up}});
      break;
    }
    case SynthAction::pick_up: {
      const int arm = limb_of(action.side);
      const double bend = 0.9 + 0.4 * v[1];
      Angles reach = stand, hold = stand;
      set_spine(reach, bend);
      for (int f = 0; f < 2; ++f) {
        set_leg(reach, f, 0.35, 0.05, 0.5 + 0.4 * v[2]);
        set_arm(reach, f, 0.6 * bend, 0.1, 0, 0.2);
      }
      set_arm(reach, arm, 0.9 * bend + 0.2, 0.05, 0, 0.05);
      set_arm(hold, arm, 0.5, 0.1, 0, 1.5);
      keys({{0.35 * d, reach}, {0.5 * d, reach}, {0.8 * d, hold}});
      break;
    }
    case SynthAction::throw_: {
      const int arm = limb_of(action.side), other = 1 - arm;
      const double sign = side_sign(arm);
      Angles windup = stand, release = stand, follow = stand;
      set_arm(windup, arm, -0.6, 1.6, 0, 1.6);
      set_arm(windup, other, 0.8, 0.2, 0, 0.4);
      set_spine(windup, -0.1, -sign * 0.4);
      set_arm(release, arm, 2.2, 0.6, 0, 0.2);
      set_spine(release, 0.25, sign * 0.35);
      set_arm(follow, arm, 1.0, 0.1, -0.4, 0.3);
      set_spine(follow, 0.3, sign * 0.3);
      const double t0 = std::max(0.1, (d - 1.5) / 2);
      keys({{t0 + 0.55, windup}, {t0 + 0.72, release}, {t0 + 1.0, follow}});
      break;
    }
    case SynthAction::count: fail(Status::internal, "synth: no such action");
  }
  return plan;
}

// Rest-pose offsets of every joint from its parent for a 1.72 m subject (metres).
const std::array<V3, J> kRest = {{
    {0, 0, 0},          {0.085, -0.075, -0.01}, {-0.085, -0.075, -0.01}, {0, 0.11, -0.02},
    {0.01, -0.39, 0},   {-0.01, -0.39, 0},      {0, 0.135, 0.01},        {0, -0.40, -0.04},
    {0, -0.40, -0.04},  {0, 0.055, 0},          {0.01, -0.055, 0.125},   {-0.01, -0.055, 0.125},
    {0, 0.22, -0.03},   {0.075, 0.115, -0.01},  {-0.075, 0.115, -0.01},  {0, 0.085, 0.05},
    {0.11, 0.035, -0.01}, {-0.11, 0.035, -0.01}, {0, -0.26, -0.01},      {0, -0.26, -0.01},
    {0, -0.25, 0.01},   {0, -0.25, 0.01},
}};

// Smooth small sway of the upper body, so no two clips hold their arms alike.
struct Sway {
  std::array<double, 3> amp{}, hz{}, phase{};
};

// --- locomotion: footsteps, heel-to-toe roll, swing paths and a pelvis that follows the steps ---
//
// A run of consecutive gait actions is solved over its whole time span: the pelvis path is the
// integral of the blended gait's velocity and heading rate; footsteps fall where the pelvis will be
// at their mid-stance; a planted foot rolls from the heel (pivot under the ankle) to flat to the
// toe (pivot at the toe joint); a swing is a quintic from the position, velocity and acceleration
// of the foot at toe-off to those at the next strike, plus a lift with zero slope at both ends, so
// a foot is continuous in position and velocity through every contact change. The legs reach the
// feet by IK; where a leg could not reach a planted foot (or a walk's swing foot ahead of it), the
// pelvis is lowered by a smoothed envelope (other swing feet are pulled along by their legs). A run that
// hands over to another action slows down and ends standing, feet side by side.

constexpr double kSubstep = 1.0 / 80;  // integration step of the pelvis path and the gait phase
constexpr double kGaitBlend = 0.4;     // half-width of the cross-fade between two gaits
constexpr double kPreRoll = 2.0;       // a clip that starts in a gait has walked this long before
constexpr double kSettle = 0.35;       // a run that stops stands still this long at its end
constexpr double kToeOut[2] = {0.08, -0.08};
constexpr int kDropRadius = 3;         // frames of the pelvis drop's envelope and smoothing
constexpr double kMaxRollRate = 6.0;   // rad/s of the foot's pitch at a strike
constexpr double kMaxDrop = 0.15;      // m: the pelvis is never lowered further for a leg's reach
constexpr double kMaxSwingDrop = 0.04; // m: nor further for a swing foot that its leg can pull
constexpr double kPulledReach = 0.99;  // share of the leg's length that a lifted foot's IK reaches exactly
// A leg pulled by its swing foot beyond the reach it follows exactly keeps at least this share of
// the knee's bend at that reach (0.23 rad at 0.99 of the leg's length; a lower limit bends it
// sooner and the knee swings less fast near full extension).
constexpr double kPulledKneeShare = 0.8;
constexpr double kReachRelease = 0.6;  // per frame: the share of a released reach drop that remains
constexpr double kFullStrideSpan = 2.5; // s: a run that starts and stops within less keeps its stride lower
constexpr double kCloseMargin = 0.1;   // s: a stopping run's closing step lands this long before its end
constexpr double kApart = 0.2;         // m: a foot this far from beside the other takes a closing step
constexpr double kLandEase = 0.2;      // s: a keyframed action's landing foot settles this long

double smootherstep(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * u * (u * (6 * u - 15) + 10);
}
// Quintic Hermite from (p0, v0, a0) to (p1, v1, a1), derivatives per unit of u.
double quintic(double p0, double v0, double a0, double p1, double v1, double a1, double u) {
  const double u2 = u * u, u3 = u2 * u, u4 = u3 * u, u5 = u4 * u;
  return (1 - 10 * u3 + 15 * u4 - 6 * u5) * p0 + (u - 6 * u3 + 8 * u4 - 3 * u5) * v0 +
         0.5 * (u2 - 3 * u3 + 3 * u4 - u5) * a0 + (10 * u3 - 15 * u4 + 6 * u5) * p1 +
         (-4 * u3 + 7 * u4 - 3 * u5) * v1 + 0.5 * (u3 - 2 * u4 + u5) * a1;
}
Quat about(V3 axis, double angle) {
  const double s = std::sin(angle / 2);
  return {std::cos(angle / 2), s * axis.x, s * axis.y, s * axis.z};
}
V3 ahead(double yaw) { return {std::sin(yaw), 0, std::cos(yaw)}; }
V3 leftward(double yaw) { return {std::cos(yaw), 0, -std::sin(yaw)}; }
// A body-frame offset (x to the left, z ahead) turned by `yaw`.
V3 turned(double yaw, double x, double z) { return x * leftward(yaw) + z * ahead(yaw); }

// The body standing (pose stand_pose(), heading 0): what a run starts and ends with.
struct Stand {
  std::array<V3, 2> ankle;      // relative to the pelvis
  std::array<double, 2> reach;  // hip to ankle: a leg is never stretched further
  double height = 0;            // pelvis above the floor
  double ankle_flat = 0;        // ankle above the floor with the foot flat
};

struct FootPose {
  V3 ankle;
  Quat rot;
  double pitch = 0, yaw = 0;
  bool swinging = false;
};

// One planted interval of a foot: flat ankle position and yaw, the pitch it lands with and the
// pitch it leaves with; open ends for a stance before the run or after it stops.
struct Stance {
  double t_land = -1e30, t_off = 1e30;
  V3 print;
  double yaw = 0, heel_pitch = 0, toe_pitch = 0, push_rate = 5, push_ease = 0;
  double lift = 0, lift_early = 0;  // of the swing that ends in this stance
};

struct RunStart {
  V3 root;
  double heading = 0;
  std::array<V3, 2> print;
  std::array<double, 2> yaw{};
};

struct RunFrame {
  V3 root;
  double heading = 0, pelvis_yaw = 0;
  Angles pose{};  // spine and arms; the legs follow the feet
  std::array<FootPose, 2> feet;
  std::array<bool, 2> contact{};
  double extension = 1;  // the gait's longest leg, as a share of the leg's length
  double intensity = 0;  // 0 standing .. 1 in full stride
  bool walking = true;   // a gait with double support (duty >= 0.5)
};

// The longest hip-to-ankle distance of leg f in a gait of the given extension: eased in from the
// standing leg's reach (from full extension the knee would bend in a frame as the limit came into
// play).
double gait_reach(const Stand& stand, const std::array<V3, J>& off, int f, double extension, double intensity) {
  const double longest = std::min(stand.reach[f], extension * (norm(off[kKnee[f]]) + norm(off[kAnkle[f]])));
  return lerp(stand.reach[f], longest, intensity);
}

class Stepper {
 public:
  // Plans [first, last] are gaits, back to back; the run ends at t_b (and stops there when
  // `stops`); `start` is the standing state it begins from, or null for a clip that starts in it.
  Stepper(const std::vector<Plan>& plans, size_t first, size_t last, double t_b, bool stops,
          const RunStart* start, const std::array<V3, J>& off, const Stand& stand)
      : plans_(plans), first_(first), last_(last), off_(off), stand_(stand) {
    t_a_ = plans[first].action.start;
    t_b_ = t_b;
    stops_ = stops;
    ramp_in_ = start != nullptr;
    t0_ = ramp_in_ ? t_a_ : t_a_ - kPreRoll;
    // Speeding up and slowing down take about two steps at walking speed and more when running.
    const double span = t_b_ - t_a_;
    const double ramp = std::clamp(0.45 * plans[first].gait.speed, 0.6, 1.4);
    ramp_in_len_ = std::min(ramp, (stops_ ? 0.45 : 0.7) * span);
    ramp_ = std::min(std::clamp(0.45 * plans[last].gait.speed, 0.6, 1.4), (ramp_in_ ? 0.45 : 0.7) * span);
    t_e_ = stops_ ? t_b_ - kSettle : 1e30;
    // A run that starts and stops within a short span never reaches its full stride (its first
    // step would be as long as a full stride's, leaving the other foot dragged behind).
    if (ramp_in_ && stops_) peak_ = std::min(1.0, span / kFullStrideSpan);
    integrate(start);
    place_steps(start);
    if (stops_ && steps_[0].size() == 1 && steps_[1].size() == 1) {
      // Too short to take a step: the body stands (a stride that comes in and goes out again
      // within a few frames would dip the pelvis and bend the knees in one).
      still_ = true;
      integrate(start);
      place_steps(start);
    }
  }

  // A jump plan (plans[index], both feet together) from standing at `start`: the pelvis height
  // through crouch, push, ballistic flight, landing and recovery is a C1 cubic Hermite through
  // those key heights; the feet push off from the toes and land toes first.
  Stepper(const std::vector<Plan>& plans, size_t index, const RunStart& start, const std::array<V3, J>& off,
          const Stand& stand)
      : plans_(plans), first_(index), last_(index), off_(off), stand_(stand), jump_(true), start_(start) {
    const Plan& plan = plans[index];
    t_a_ = t0_ = plan.action.start;
    t_b_ = t_a_ + plan.action.duration;
    jump_base_ = t_a_ + plan.shift;
    const double h = stand.height;
    knots_.push_back({t_a_, h, 0});
    for (int f = 0; f < 2; ++f) {
      Stance s;
      s.print = start.print[f];
      s.print.y = stand.ankle_flat;
      s.yaw = start.yaw[f];
      steps_[f] = {s};
    }
    for (const Flight& fl : plan.flights) {
      const double depth = 0.08 + 0.4 * fl.height, v = kGravity * (fl.t1 - fl.t0) / 2;
      const double t_to = jump_base_ + fl.t0, t_land = jump_base_ + fl.t1;
      knots_.push_back({jump_base_ + fl.begin, h, 0});
      knots_.push_back({t_to - fl.push, h - depth, 0});
      knots_.push_back({t_to, h + 0.02, v});
      knots_.push_back({t_land, h + 0.02, -v});  // a cubic between these two is the parabola
      knots_.push_back({t_land + fl.land, h - 0.8 * depth, 0});
      knots_.push_back({jump_base_ + fl.end, h, 0});
      moves_.push_back({t_to - fl.push, t_land + fl.land, fl.distance});
      for (int f = 0; f < 2; ++f) {
        Stance& prev = steps_[f].back();
        prev.t_off = t_to;
        prev.toe_pitch = -0.6;
        Stance s;
        s.t_land = t_land;
        s.print = prev.print + fl.distance * ahead(start.heading);
        s.yaw = prev.yaw;
        s.heel_pitch = -0.3;
        s.lift = fl.height + 0.03;
        steps_[f].push_back(s);
      }
    }
    knots_.push_back({t_b_, h, 0});
  }

  // Frames [begin, end) at kFps, the pelvis lowered where a leg could not reach.
  std::vector<RunFrame> frames(int begin, int end) const {
    const int lead = ramp_in_ ? 0 : 2 * kDropRadius;
    std::vector<RunFrame> out;
    for (int f = begin - lead; f < end + 2 * kDropRadius; ++f) out.push_back(frame(f / kFps));
    const int n = static_cast<int>(out.size());
    std::vector<double> drop(n, 0), wide(n, 0);
    // Planted feet, and in a walk swing feet reaching ahead for their strike; other swing feet out
    // of reach lower the pelvis by at most kMaxSwingDrop and are pulled along by their legs beyond
    // (the IK clamps): a runner's trailing foot would keep the pelvis low through the flight.
    for (int i = 0; i < n; ++i)
      for (int f = 0; f < 2; ++f) {
        const RunFrame& r = out[i];
        const Quat rot = axis_angle(1, r.heading + r.pelvis_yaw);
        const V3 hip = r.root + rotate(rot, off_[kHip[f]]);
        const V3 to = r.feet[f].ankle - hip;
        const bool pulled = !r.contact[f] && (!r.walking || dot(to, ahead(r.heading)) < 0);
        const double reach = gait_reach(stand_, off_, f, r.extension, r.intensity);
        const double across2 = to.x * to.x + to.z * to.z, reach2 = reach * reach;
        const double highest = across2 < reach2 ? r.feet[f].ankle.y + std::sqrt(reach2 - across2) : r.feet[f].ankle.y;
        drop[i] = std::max(drop[i], pulled ? std::min(kMaxSwingDrop, hip.y - highest) : hip.y - highest);
      }
    // An envelope (running maximum), then a triangular blur of the same radius: never below the
    // drop a frame needs, and smooth.
    for (int i = 0; i < n; ++i)
      for (int k = -kDropRadius; k <= kDropRadius; ++k) wide[i] = std::max(wide[i], drop[std::clamp(i + k, 0, n - 1)]);
    for (int i = 0; i < n; ++i) {
      double sum = 0, weight = 0;
      for (int k = -kDropRadius; k <= kDropRadius; ++k) {
        const double w = kDropRadius + 1 - std::abs(k);
        sum += w * wide[std::clamp(i + k, 0, n - 1)];
        weight += w;
      }
      drop[i] = std::min(kMaxDrop, sum / weight);
    }
    std::vector<RunFrame> kept(out.begin() + lead, out.begin() + lead + (end - begin));
    for (int i = 0; i < end - begin; ++i) kept[i].root.y -= drop[i + lead];
    return kept;
  }

 private:
  // The gait at time t: the action's own, cross-faded with its neighbour near a boundary.
  GaitParams params(double t) const {
    size_t i = first_;
    while (i < last_ && plans_[i + 1].action.start <= t) ++i;
    const Plan& cur = plans_[i];
    const double start = cur.action.start, end = start + cur.action.duration;
    if (i < last_ && t > end - kGaitBlend)
      return blend(cur.gait, plans_[i + 1].gait, smootherstep((t - end + kGaitBlend) / (2 * kGaitBlend)));
    if (i > first_ && t < start + kGaitBlend)
      return blend(plans_[i - 1].gait, cur.gait, smootherstep((t - start + kGaitBlend) / (2 * kGaitBlend)));
    return cur.gait;
  }
  double turn_rate(double t) const {
    size_t i = first_;
    while (i < last_ && plans_[i + 1].action.start <= t) ++i;
    const Plan& cur = plans_[i];
    const double start = cur.action.start, end = start + cur.action.duration;
    double rate = heading_rate(cur, t - start);
    if (i < last_ && t > end - kGaitBlend)
      rate = lerp(rate, heading_rate(plans_[i + 1], t - plans_[i + 1].action.start),
                  smootherstep((t - end + kGaitBlend) / (2 * kGaitBlend)));
    else if (i > first_ && t < start + kGaitBlend)
      rate = lerp(heading_rate(plans_[i - 1], t - plans_[i - 1].action.start), rate,
                  smootherstep((t - start + kGaitBlend) / (2 * kGaitBlend)));
    return rate;
  }
  // 0 standing, 1 in full stride: ramps in from a standing start and out to a stop.
  double intensity(double t) const {
    if (still_) return 0;
    double e = ramp_in_ ? smootherstep((t - t_a_) / ramp_in_len_) : 1.0;
    if (stops_) e *= 1 - smootherstep((t - (t_e_ - ramp_)) / ramp_);
    return e * peak_;
  }

  void integrate(const RunStart* start) {
    const double t_end = stops_ ? t_b_ : t_b_ + 1.5;  // an open run steps on past the clip
    const int n = static_cast<int>(std::ceil((t_end - t0_) / kSubstep)) + 2;
    x_.resize(n);
    z_.resize(n);
    heading_.resize(n);
    phase_.resize(n);
    const GaitParams g0 = params(t0_);
    const bool right_first = plans_[first_].action.vary[7] >= 0.5;
    // A standing start lifts its first foot 0.3 s in; a clip's first gait starts anywhere.
    double phase = ramp_in_ ? g0.duty - 0.3 * g0.cadence + (right_first ? 0.0 : 0.5) : plans_[first_].action.vary[7];
    double x = start ? start->root.x : 0, z = start ? start->root.z : 0, heading = start ? start->heading : 0;
    for (int i = 0; i < n; ++i) {
      x_[i] = x;
      z_[i] = z;
      heading_[i] = heading;
      phase_[i] = phase;
      const double t = t0_ + (i + 0.5) * kSubstep;
      const GaitParams g = params(t);
      const double e = intensity(t), turn = e * turn_rate(t);
      const double mid = heading + 0.5 * turn * kSubstep;
      heading += turn * kSubstep;
      x += e * g.speed * std::sin(mid + g.dir) * kSubstep;
      z += e * g.speed * std::cos(mid + g.dir) * kSubstep;
      phase += g.cadence * kSubstep;
    }
    if (!start) {
      // The clip's frame 0 faces +Z at the origin.
      const double h0 = sample(heading_, 0), x0 = sample(x_, 0), z0 = sample(z_, 0);
      const double c = std::cos(-h0), s = std::sin(-h0);
      for (int i = 0; i < n; ++i) {
        const double dx = x_[i] - x0, dz = z_[i] - z0;
        x_[i] = c * dx + s * dz;
        z_[i] = -s * dx + c * dz;
        heading_[i] -= h0;
      }
    }
  }
  double sample(const std::vector<double>& a, double t) const {
    const double u = std::clamp((t - t0_) / kSubstep, 0.0, static_cast<double>(a.size() - 1));
    const size_t i = std::min(static_cast<size_t>(u), a.size() - 2);
    return lerp(a[i], a[i + 1], u - i);
  }
  V3 path(double t) const { return {sample(x_, t), 0, sample(z_, t)}; }
  double time_of_phase(double q) const {
    const auto it = std::lower_bound(phase_.begin(), phase_.end(), q);
    if (it == phase_.begin()) return t0_;
    if (it == phase_.end()) return t0_ + (phase_.size() - 1) * kSubstep;
    const size_t i = it - phase_.begin();
    return t0_ + (i - 1 + (q - phase_[i - 1]) / (phase_[i] - phase_[i - 1])) * kSubstep;
  }
  V3 standing_print(int f, double t, double width) const {
    const double h = sample(heading_, t);
    V3 p = path(t) + turned(h, width * stand_.ankle[f].x, stand_.ankle[f].z);
    p.y = stand_.ankle_flat;
    return p;
  }

  void place_steps(const RunStart* start) {
    for (int f = 0; f < 2; ++f) {
      Stance s;
      s.print = start ? start->print[f] : standing_print(f, t0_, 1);
      s.print.y = stand_.ankle_flat;
      s.yaw = start ? start->yaw[f] : sample(heading_, t0_) + kToeOut[f];
      steps_[f] = {s};
    }
    // Strikes at every half stride of the phase: the left foot at integers, the right between.
    const int k_begin = static_cast<int>(std::ceil(2 * phase_.front() + 1e-9));
    const int k_end = static_cast<int>(std::floor(2 * phase_.back()));
    for (int k = k_begin; k <= k_end; ++k) {
      const int f = ((k % 2) + 2) % 2;
      const double t_land = time_of_phase(0.5 * k);
      // Past the settle a foot left far from beside the other (a short run's second foot) still
      // takes one closing step if it lands in time; else the pelvis would drag it.
      const bool closing = t_land > t_e_;
      if (closing && t_land > t_b_ - kCloseMargin) break;
      if (closing && !apart(f)) continue;
      const GaitParams g = params(t_land);
      Stance& prev = steps_[f].back();
      // The stance ends at the shorter duty of the gaits it began and ends in (a walk that
      // speeds up into a run lifts its feet sooner, a run that slows down keeps its short stance).
      const double duty = prev.t_land > -1e29 ? std::min(params(prev.t_land).duty, g.duty) : g.duty;
      double t_off = std::max(time_of_phase(0.5 * (k - 2) + duty), t0_ + (ramp_in_ ? 0.25 : 0.0));
      if (prev.t_land > -1e29) t_off = std::max(t_off, prev.t_land + 0.1);
      if (t_land - t_off < 0.6 * (1 - duty) / g.cadence) continue;  // too short a swing: wait a stride
      prev.t_off = t_off;
      prev.toe_pitch = params(t_off).toe_pitch * intensity(t_off);
      prev.push_rate = params(t_off).push_rate;
      prev.push_ease = params(t_off).push_ease;
      Stance s;
      s.t_land = t_land;
      const double t_mid = std::min(t_land + 0.5 * g.duty / g.cadence, t_b_);
      const double e = intensity(t_land);
      s.print = standing_print(f, t_mid, lerp(1.0, g.width, e));
      s.yaw = sample(heading_, t_mid) + kToeOut[f];
      s.heel_pitch = g.heel_pitch * e;
      const double t_swing = 0.5 * (t_off + t_land);
      const GaitParams swing = params(t_swing);
      s.lift = swing.clearance * (0.4 + 0.6 * intensity(t_swing));
      s.lift_early = swing.lift_early;
      steps_[f].push_back(s);
      if (closing) break;
    }
    if (stops_) stop_over_last_steps();
  }

  // Whether foot f's last print is more than kApart from where standing beside the other foot's
  // last print would put it.
  bool apart(int f) const {
    const Stance &own = steps_[f].back(), &other = steps_[1 - f].back();
    const double h = other.yaw - kToeOut[1 - f];
    const V3 beside = other.print - turned(h, stand_.ankle[1 - f].x, stand_.ankle[1 - f].z) +
                      turned(h, stand_.ankle[f].x, stand_.ankle[f].z);
    return std::hypot(own.print.x - beside.x, own.print.z - beside.z) > kApart;
  }

  // A run that stops ends with the pelvis over its last footprints (a foot that had no time to
  // step counts with the print it stood on): the path is eased onto them over the slow-down, and
  // the feet that stepped stand where the standing pose puts them.
  void stop_over_last_steps() {
    const double heading = sample(heading_, t_b_);
    V3 target;
    for (int f = 0; f < 2; ++f)
      target = target + 0.5 * (steps_[f].back().print - turned(heading, stand_.ankle[f].x, stand_.ankle[f].z));
    const V3 shift = target - path(t_b_);
    for (size_t i = 0; i < x_.size(); ++i) {
      const double w = smootherstep((t0_ + i * kSubstep - (t_e_ - ramp_)) / ramp_);
      x_[i] += w * shift.x;
      z_[i] += w * shift.z;
    }
    for (int f = 0; f < 2; ++f)
      if (steps_[f].size() > 1) {
        steps_[f].back().print = standing_print(f, t_b_, 1);
        steps_[f].back().yaw = heading + kToeOut[f];
      }
  }

  FootPose stance_pose(const Stance& s, int f, double t) const {
    const double len = s.t_off - s.t_land;
    // The foot rotates fastest at the strike and at toe-off and comes to flat smoothly, so the
    // swing starts and ends with the foot's own velocity.
    const double roll = std::min(0.18, 0.35 * len), push = std::min(0.32, 0.5 * len);
    // Short stances roll less: the foot turns at most kMaxRollRate at the strike, its push rate at
    // toe-off.
    const double strike = std::clamp(s.heel_pitch, -kMaxRollRate * roll / 3, kMaxRollRate * roll / 3);
    const double most_leave = s.push_rate * push / (3 - s.push_ease);
    const double leave = std::clamp(s.toe_pitch, -most_leave, most_leave);
    double pitch = 0;
    if (t < s.t_land + roll) pitch = strike * std::pow(1 - std::clamp((t - s.t_land) / roll, 0.0, 1.0), 3);
    if (t > s.t_off - push) {
      // u^3 (1 + e - e u): zero rate and curvature as the heel leaves the floor; at toe-off the
      // rate (3 - e) / push of the pitch and (1 - e) of a cubic's angular acceleration.
      const double u = std::clamp((t - (s.t_off - push)) / push, 0.0, 1.0);
      pitch = leave * u * u * u * (1 + s.push_ease - s.push_ease * u);
    }
    const Quat yaw = axis_angle(1, s.yaw);
    const V3 toe = s.print + rotate(yaw, off_[kToe[f]]);
    const V3 heel = V3{s.print.x, kToeClearance, s.print.z} - 0.03 * ahead(s.yaw);
    const V3 pivot = pitch >= 0 ? heel : toe;
    const Quat q = about(leftward(s.yaw), -pitch);
    return {pivot + rotate(q, s.print - pivot), q * yaw, pitch, s.yaw};
  }

  FootPose foot(int f, double t, bool& planted) const {
    const auto& steps = steps_[f];
    size_t i = 0;
    while (i + 1 < steps.size() && steps[i + 1].t_land <= t) ++i;
    const Stance& a = steps[i];
    planted = t <= a.t_off;
    if (planted) return stance_pose(a, f, t);
    const Stance& b = steps[i + 1];
    const double span = b.t_land - a.t_off, u = (t - a.t_off) / span, h = 1e-3;
    const FootPose a0 = stance_pose(a, f, a.t_off), a1 = stance_pose(a, f, a.t_off - h),
                   a2 = stance_pose(a, f, a.t_off - 2 * h);
    const FootPose b0 = stance_pose(b, f, b.t_land), b1 = stance_pose(b, f, b.t_land + h),
                   b2 = stance_pose(b, f, b.t_land + 2 * h);
    auto path = [&](double p0, double p1, double p2, double q0, double q1, double q2) {
      return quintic(p0, (p0 - p1) / h * span, (p0 - 2 * p1 + p2) / (h * h) * span * span, q0,
                     (q1 - q0) / h * span, (q2 - 2 * q1 + q0) / (h * h) * span * span, u);
    };
    FootPose p;
    p.ankle = {path(a0.ankle.x, a1.ankle.x, a2.ankle.x, b0.ankle.x, b1.ankle.x, b2.ankle.x),
               path(a0.ankle.y, a1.ankle.y, a2.ankle.y, b0.ankle.y, b1.ankle.y, b2.ankle.y),
               path(a0.ankle.z, a1.ankle.z, a2.ankle.z, b0.ankle.z, b1.ankle.z, b2.ankle.z)};
    // The pitch matches the rates only (a quintic would swing far to meet the roll's curvature).
    // The toe-off's rate fades as u (1 - u)^3 rather than the cubic's u (1 - u)^2: a run pushing
    // off at -0.6 rad kept turning toe-down through a long swing and put its toe 1-3 cm into the
    // floor before the strike.
    const double leave_rate = (a0.pitch - a1.pitch) / h * span;
    p.pitch = hermite(a0.pitch, b0.pitch, 0, (b1.pitch - b0.pitch) / h * span, u) + leave_rate * u * std::pow(1 - u, 3);
    // The lift peaks early in the swing, with zero slope and curvature at both ends.
    const double w = u + b.lift_early * u * (1 - u);
    p.ankle.y += b.lift * 64 * std::pow(w * (1 - w), 3);
    p.yaw = lerp(a.yaw, b.yaw, smootherstep(u));
    p.swinging = true;
    p.rot = about(leftward(p.yaw), -p.pitch) * axis_angle(1, p.yaw);
    return p;
  }

  RunFrame jump_frame(double t) const {
    RunFrame r;
    r.heading = start_.heading;
    double travelled = 0;
    for (const auto& m : moves_) travelled += m.distance * smootherstep((t - m.t0) / (m.t1 - m.t0));
    r.root = start_.root + travelled * ahead(r.heading);
    size_t k = 0;
    while (k + 2 < knots_.size() && knots_[k + 1].t <= t) ++k;
    const Knot &a = knots_[k], &b = knots_[k + 1];
    const double span = std::max(b.t - a.t, 1e-9), u = std::clamp((t - a.t) / span, 0.0, 1.0);
    r.root.y = hermite(a.y, b.y, a.v * span, b.v * span, u);
    r.pose = plans_[first_].track.eval(t - jump_base_);
    r.pose[0] = {};
    for (int f = 0; f < 2; ++f) r.feet[f] = foot(f, t, r.contact[f]);
    return r;
  }

  RunFrame frame(double t) const {
    if (jump_) return jump_frame(t);
    RunFrame r;
    const GaitParams g = params(t);
    const double e = intensity(t), phase = sample(phase_, t), stance_mid = g.duty / 2;
    r.heading = sample(heading_, t);
    r.root = path(t) + turned(r.heading, g.sway * e * std::cos(2 * kPi * (phase - stance_mid)), 0);
    r.root.y = stand_.height - e * g.crouch + g.bob * e * std::cos(4 * kPi * (phase - stance_mid));
    // The pelvis turns with the leg that swings forward; the chest and arms counter it.
    const double stride = std::cos(2 * kPi * phase);
    r.pelvis_yaw = -g.pelvis_yaw * e * stride;
    r.pose = stand_pose();
    r.pose[0] = {0, r.pelvis_yaw, 0};
    for (int limb = 0; limb < 2; ++limb) {
      // An arm swings forward with the opposite leg (the right leg leads at phase 0.5).
      const double swing = limb == 0 ? -stride : stride;
      set_arm(r.pose, limb, e * g.arm * swing, 0.10 + e * g.arm_out, 0,
              lerp(0.2, g.elbow, e) + e * g.elbow_swing * 0.25 * (1 + swing) * (1 + swing));
    }
    set_spine(r.pose, e * g.lean, e * g.twist * stride);
    for (int f = 0; f < 2; ++f) r.feet[f] = foot(f, t, r.contact[f]);
    r.extension = g.extension;
    r.intensity = e;
    r.walking = g.duty >= 0.5;
    return r;
  }

  const std::vector<Plan>& plans_;
  size_t first_, last_;
  const std::array<V3, J>& off_;
  const Stand& stand_;
  double t_a_ = 0, t_b_ = 0, t0_ = 0, t_e_ = 0, ramp_ = 0, ramp_in_len_ = 0;
  bool stops_ = false, ramp_in_ = false, still_ = false;
  double peak_ = 1;  // the highest intensity the run reaches
  std::vector<double> x_, z_, heading_, phase_;  // at t0_ + i * kSubstep
  std::array<std::vector<Stance>, 2> steps_;
  // A jump: pelvis heights (time, height, vertical velocity) and forward moves.
  bool jump_ = false;
  RunStart start_;
  double jump_base_ = 0;
  struct Knot {
    double t, y, v;
  };
  struct Move {
    double t0, t1, distance;
  };
  std::vector<Knot> knots_;
  std::vector<Move> moves_;
};

class Animator {
 public:
  Animator(const std::vector<Plan>& plans, const std::array<V3, J>& offsets,
           const std::array<Sway, J>& sway)
      : plans_(plans), off_(offsets), sway_(sway) {
    // The standing body at heading 0, feet flat with their toe-out.
    for (int f = 0; f < 2; ++f) foot_yaw_[f] = kToeOut[f];
    Pose p;
    p.a = stand_pose();
    forward_kinematics(p);
    const double lowest = std::min({rel_[kAnkle[0]].y, rel_[kToe[0]].y, rel_[kAnkle[1]].y, rel_[kToe[1]].y});
    stand_.height = kToeClearance - lowest;
    stand_.ankle_flat = kToeClearance - off_[kToe[0]].y;
    for (int f = 0; f < 2; ++f) {
      stand_.ankle[f] = rel_[kAnkle[f]];
      stand_.reach[f] = norm(rel_[kAnkle[f]] - rel_[kHip[f]]);
    }
    foot_yaw_ = {};
  }

  void run(int frames, SynthClip& clip) {
    clip.motion.frames = frames;
    clip.motion.joints = J;
    clip.motion.xyz.assign(static_cast<size_t>(frames) * J * 3, 0.f);
    clip.contact.assign(frames, {false, false});
    // Runs of consecutive gaits, each solved as a whole; a gait that stops stepping early (side
    // step) ends its run.
    struct Run {
      size_t first, last;
      int frame_begin, frame_end;
      double t_b;
    };
    std::vector<Run> runs;
    for (size_t i = 0; i < plans_.size(); ++i) {
      if (plans_[i].is_jump) {
        const double t_b = plans_[i].action.start + plans_[i].action.duration;
        runs.push_back({i, i, static_cast<int>(std::ceil(plans_[i].action.start * kFps - 1e-9)),
                        std::min(frames, static_cast<int>(std::ceil(t_b * kFps - 1e-9))), t_b});
        continue;
      }
      if (!plans_[i].is_gait) continue;
      size_t j = i;
      while (j + 1 < plans_.size() && plans_[j + 1].is_gait && plans_[j].steps_end >= plans_[j].action.duration) ++j;
      const Plan& last = plans_[j];
      const double t_b = last.action.start + std::min(last.action.duration, last.steps_end);
      runs.push_back({i, j, static_cast<int>(std::ceil(plans_[i].action.start * kFps - 1e-9)),
                      std::min(frames, static_cast<int>(std::ceil(t_b * kFps - 1e-9))), t_b});
      i = j;
    }
    size_t next_run = 0;
    std::vector<RunFrame> solved;
    int solved_begin = 0;
    for (int t = 0; t < frames; ++t) {
      while (next_run < runs.size() && runs[next_run].frame_end <= t) ++next_run;
      const Run* run = next_run < runs.size() && runs[next_run].frame_begin <= t ? &runs[next_run] : nullptr;
      if (run && t == run->frame_begin) {
        const bool stops = run->t_b < frames / kFps - 1e-9;
        const RunStart start = t == 0 ? standing_at_origin() : standing_state();
        if (plans_[run->first].is_jump)
          solved = Stepper(plans_, run->first, start, off_, stand_).frames(run->frame_begin, run->frame_end);
        else
          solved = Stepper(plans_, run->first, run->last, run->t_b, stops, t == 0 ? nullptr : &start, off_, stand_)
                       .frames(run->frame_begin, run->frame_end);
        solved_begin = run->frame_begin;
      }
      if (run)
        step_run(solved[t - solved_begin], t / kFps);
      else
        step(t / kFps, t == 0);
      for (int j = 0; j < J; ++j) {
        float* out = clip.motion.at(t, j);
        out[0] = static_cast<float>(pos_[j].x);
        out[1] = static_cast<float>(pos_[j].y);
        out[2] = static_cast<float>(pos_[j].z);
      }
      clip.contact[t] = planted_;
    }
    // Frame 0's pelvis at the origin (a clip that starts mid-stride sways off its path).
    const float x0 = clip.motion.at(0, 0)[0], z0 = clip.motion.at(0, 0)[2];
    for (int t = 0; t < frames; ++t)
      for (int j = 0; j < J; ++j) {
        clip.motion.at(t, j)[0] -= x0;
        clip.motion.at(t, j)[2] -= z0;
      }
  }

 private:
  RunStart standing_at_origin() const {
    RunStart s;
    s.root = {0, stand_.height, 0};
    for (int f = 0; f < 2; ++f) {
      s.print[f] = stand_.ankle[f];
      s.yaw[f] = kToeOut[f];
    }
    return s;
  }

  // Where a run that starts now stands: the pelvis, the heading and the feet.
  RunStart standing_state() const {
    RunStart s;
    s.root = root_;
    s.heading = heading_;
    for (int f = 0; f < 2; ++f) {
      s.print[f] = planted_[f] ? lock_[f] : pos_[kAnkle[f]];
      s.yaw[f] = foot_yaw_[f];
    }
    return s;
  }

  // A frame of a run: the upper body by FK from the pelvis, the legs by IK to the solved feet;
  // leaves the state a following action starts from (feet planted where they stand).
  void step_run(const RunFrame& r, double t) {
    Pose p;
    p.a = r.pose;
    add_sway(p.a, t);
    heading_ = r.heading;
    planted_ = r.contact;
    for (int f = 0; f < 2; ++f) foot_yaw_[f] = r.feet[f].yaw;
    forward_kinematics(p);
    root_ = r.root;
    for (int f = 0; f < 2; ++f) {
      foot_rot_[f] = r.feet[f].rot;
      // Knees point where the pelvis faces (a spin's feet turn faster than its hips).
      // A swing foot beyond the gait's reach (the planted legs' limit) bends the knee softly.
      leg_ik(f, r.feet[f].ankle - root_, turned(heading_ + r.pelvis_yaw, 0, 1) + V3{0, -0.35, 0},
             r.feet[f].swinging ? gait_reach(stand_, off_, f, r.extension, r.intensity) : 0.0);
      lock_[f] = r.feet[f].ankle;
      releasing_[f] = false;
      land_age_[f] = 1e9;
    }
    // The action that follows solves the pelvis from its anchor foot, as if it stood where the
    // standing pose puts it: the difference is kept, so the pelvis does not move at the handover
    // (a run that stops brings its last-stepping feet there; a foot that did not step is apart).
    anchor_ = planted_[0] ? 0 : planted_[1] ? 1 : -1;
    for (int f = 0; f < 2; ++f) {
      lock_shift_[f] = turned(heading_, stand_.ankle[f].x, stand_.ankle[f].z) - (lock_[f] - root_);
      lock_shift_[f].y = 0;
      if (planted_[f] && std::hypot(lock_shift_[f].x, lock_shift_[f].z) < 1e-3) anchor_ = f;
    }
    velocity_ = {};
    reach_drop_ = 0;
    for (int j = 0; j < J; ++j) pos_[j] = root_ + rel_[j];
  }

  // A knee bends the way the pelvis faces, and down where the foot swings up behind the hip.
  V3 knee_pole() const { return turned(heading_, 0, 1) + V3{0, -0.35, 0}; }

  void add_sway(Angles& a, double t) const {
    for (int j = 0; j < J; ++j)
      for (int k = 0; k < 3; ++k)
        a[j][k] += sway_[j].amp[k] * std::sin(2 * kPi * sway_[j].hz[k] * t + sway_[j].phase[k]);
  }

  Pose pose_at(double t) const {
    size_t i = 0;
    while (i + 1 < plans_.size() && plans_[i + 1].action.start <= t) ++i;
    const Plan& cur = plans_[i];
    const double start = cur.action.start, end = start + cur.action.duration;
    Pose p = eval_plan(cur, t - start);
    if (i + 1 < plans_.size() && t > end - kBlendHalf) {
      const Plan& next = plans_[i + 1];
      p = blend(p, eval_plan(next, t - next.action.start),
                smoothstep((t - end + kBlendHalf) / (2 * kBlendHalf)));
    } else if (i > 0 && t < start + kBlendHalf) {
      const Plan& prev = plans_[i - 1];
      p = blend(eval_plan(prev, t - prev.action.start), p,
                smoothstep((t - start + kBlendHalf) / (2 * kBlendHalf)));
    }
    add_sway(p.a, t);
    return p;
  }

  // Joint positions relative to the root, in world orientation.
  void forward_kinematics(const Pose& p) {
    const auto& parents = smpl22().parents;
    std::array<Quat, J> global;
    global[0] = axis_angle(1, heading_) * euler(p.a[0]);
    rel_[0] = {};
    for (int j = 1; j < J; ++j) {
      const int parent = parents[j];
      rel_[j] = rel_[parent] + rotate(global[parent], off_[j]);
      global[j] = global[parent] * euler(p.a[j]);
      for (int f = 0; f < 2; ++f)
        if (j == kAnkle[f]) {
          // Planted feet stay level with the yaw they landed with; free feet ease towards level.
          const Quat level = axis_angle(1, foot_yaw_[f]);
          if (planted_[f]) {
            global[j] = nlerp(level, land_rot_[f], landing(f));
          } else {
            global[j] = nlerp(global[j], level, p.flat[f]);
            // A lifted foot turns from how it stood to its own kinematics over kLandEase (a foot
            // that a turn or spin left apart from the heading would swing its toe in a frame).
            if (releasing_[f] && release_age_[f] >= 0)
              global[j] = nlerp(release_rot_[f], global[j], smootherstep(release_age_[f] / kLandEase));
          }
          foot_rot_[f] = global[j];
        }
    }
  }

  // Moves the leg's knee and ankle so the ankle reaches `target` (relative to the root), keeping
  // the bone lengths; the knee bends towards `pole`. A leg that a swing foot pulls beyond
  // `soft_reach` (> 0) straightens smoothly towards kPulledKneeShare of its bend there instead of
  // snapping straight, where the knee would move ever faster for a small change of reach (knee
  // accelerations in runs).
  // Planted legs stay within it (the pelvis envelope), so a contact change is seamless.
  void leg_ik(int f, V3 target, V3 pole, double soft_reach = 0) {
    const int hip = kHip[f], knee = kKnee[f], ankle = kAnkle[f], toe = kToe[f];
    const double l1 = norm(off_[knee]), l2 = norm(off_[ankle]);
    const V3 to = target - rel_[hip];
    double d = norm(to);
    const V3 u = (1 / std::max(d, 1e-9)) * to;
    if (soft_reach > 0) {
      // cos of the knee's bend, smooth in d; capped by a tanh above the bend of soft_reach.
      auto bend_cos = [&](double reach) { return (reach * reach - l1 * l1 - l2 * l2) / (2 * l1 * l2); };
      const double c0 = bend_cos(soft_reach), c1 = std::cos(kPulledKneeShare * std::acos(std::clamp(c0, -1.0, 1.0)));
      double c = bend_cos(d);
      if (c > c0) c = c0 + (c1 - c0) * std::tanh((c - c0) / (c1 - c0));
      d = std::sqrt(std::max(0.0, l1 * l1 + l2 * l2 + 2 * l1 * l2 * c));
    }
    d = std::clamp(d, std::abs(l1 - l2) + 1e-6, (l1 + l2) * (1 - 1e-6));
    pole = pole - dot(pole, u) * u;
    if (norm(pole) < 1e-6) pole = {std::sin(heading_), 0, std::cos(heading_)};
    pole = (1 / norm(pole)) * pole;
    const double along = (l1 * l1 - l2 * l2 + d * d) / (2 * d);
    const double across = std::sqrt(std::max(0.0, l1 * l1 - along * along));
    rel_[knee] = rel_[hip] + along * u + across * pole;
    rel_[ankle] = rel_[hip] + d * u;
    rel_[toe] = rel_[ankle] + rotate(foot_rot_[f], off_[toe]);
  }

  void step(double t, bool first) {
    const Pose p = pose_at(t);
    for (int f = 0; f < 2; ++f)
      if (!planted_[f]) {
        const double toe_out = side_sign(f) * 0.08;
        foot_yaw_[f] = first ? heading_ + toe_out : lerp(foot_yaw_[f], heading_ + toe_out, 0.35);
      }
    forward_kinematics(p);
    double lowest = 1e9;
    for (int f = 0; f < 2; ++f) lowest = std::min({lowest, rel_[kAnkle[f]].y, rel_[kToe[f]].y});
    // In flight the body keeps at least the height it took off with (plus the ballistic lift):
    // tucked legs do not pull it down, and a leg reaching for the floor does not skim it.
    const double standing = kToeClearance - lowest;
    if (!p.contact[0] && !p.contact[1] && !first) {
      root_.y = std::max(standing, takeoff_height_) + p.lift;
      airborne_ = true;
    } else {
      // Landing lower than the flight's floor settles onto it over kLandEase instead of dropping.
      if (airborne_) {
        touchdown_gap_ = std::max(standing, takeoff_height_) - standing;
        touchdown_age_ = 0;
      }
      airborne_ = false;
      root_.y = standing + p.lift + touchdown_gap_ * (1 - smootherstep(touchdown_age_ / kLandEase));
      takeoff_height_ = standing;
    }
    touchdown_age_ += 1 / kFps;

    // Feet stay planted while the action wants them down; a foot is planted when it reaches the
    // floor flat (toe and ankle low).
    const double ankle_flat = kToeClearance - off_[kToe[0]].y;
    std::array<bool, 2> newly{false, false};
    for (int f = 0; f < 2; ++f) {
      if (!p.contact[f]) {
        if (planted_[f]) {
          releasing_[f] = true;
          release_age_[f] = -1;  // the gap to its own kinematics is taken once the pelvis is solved
          release_rot_[f] = foot_rot_[f];
        }
        planted_[f] = false;
      } else if (!planted_[f]) {
        const bool low = root_.y + rel_[kToe[f]].y < kToeClearance + 0.02 &&
                         root_.y + rel_[kAnkle[f]].y < ankle_flat + 0.02;
        newly[f] = low;
      }
    }
    if (anchor_ < 0 || !planted_[anchor_]) anchor_ = planted_[0] ? 0 : planted_[1] ? 1 : -1;
    V3 root = root_;
    if (anchor_ >= 0) {
      root.x = lock_[anchor_].x - rel_[kAnkle[anchor_]].x + lock_shift_[anchor_].x;
      root.z = lock_[anchor_].z - rel_[kAnkle[anchor_]].z + lock_shift_[anchor_].z;
    } else if (!first) {
      if (p.flight_velocity_set) {
        velocity_ = {std::sin(heading_) * p.flight_vz / kFps, 0, std::cos(heading_) * p.flight_vz / kFps};
      }
      root.x += velocity_.x;
      root.z += velocity_.z;
    }
    if (!first) velocity_ = {root.x - root_.x, 0, root.z - root_.z};
    root_ = root;
    for (int f = 0; f < 2; ++f)
      if (newly[f]) {
        planted_[f] = true;
        // The foot plants where it was shown (a lifted foot's release may still lag its own
        // kinematics) and settles onto the floor, turning level, over kLandEase, not in a frame.
        const V3 own = root_ + rel_[kAnkle[f]];
        const V3 shown = releasing_[f] ? released(f, own) : own;
        releasing_[f] = false;
        lock_[f] = {shown.x, ankle_flat, shown.z};
        lock_shift_[f] = {};
        land_gap_[f] = {0, shown.y - ankle_flat, 0};
        land_rot_[f] = foot_rot_[f];
        land_age_[f] = 0;
        // The yaw is taken the turn nearest the heading: after a spin the heading has wound past
        // pi, and a lifted foot easing towards it (or a gait's swing from this print) would turn
        // a whole revolution.
        const double yaw = std::atan2(2 * (foot_rot_[f].w * foot_rot_[f].y + foot_rot_[f].x * foot_rot_[f].z),
                                      1 - 2 * (foot_rot_[f].x * foot_rot_[f].x + foot_rot_[f].y * foot_rot_[f].y));
        foot_yaw_[f] = yaw + 2 * kPi * std::round((heading_ - yaw) / (2 * kPi));
        if (anchor_ < 0) anchor_ = f;
      }
    // The dip comes after the contacts are decided: a landing foot plants where it was shown.
    root_.y += p.dip;
    // A leg out of reach of its planted foot lowers the pelvis rather than dragging the foot; the
    // pelvis comes back up over a few frames (a foot that lifts would release it in one).
    const double free_y = root_.y;
    for (int f = 0; f < 2; ++f)
      if (planted_[f]) {
        const V3 to = planted_target(f) - (root_ + rel_[kHip[f]]);
        const double reach = 0.999 * (norm(off_[kKnee[f]]) + norm(off_[kAnkle[f]]));
        const double across2 = to.x * to.x + to.z * to.z;
        if (across2 < reach * reach && dot(to, to) > reach * reach)
          root_.y = lock_[f].y + std::sqrt(reach * reach - across2) - rel_[kHip[f]].y;
      }
    const double need = free_y - root_.y;
    reach_drop_ = need >= reach_drop_ || first ? need : need + kReachRelease * (reach_drop_ - need);
    root_.y = free_y - reach_drop_;
    for (int f = 0; f < 2; ++f) {
      if (planted_[f]) {
        // A landing knee starts from the bend its own kinematics gave it.
        const V3 own_knee = rel_[kKnee[f]] - rel_[kHip[f]];
        const double w = landing(f);
        leg_ik(f, planted_target(f) - root_, w * own_knee + (1 - w) * knee_pole());
      } else if (releasing_[f]) {
        // A lifted foot eases from where the IK held it back to its own kinematics over
        // kLandEase; a leg short of it bends smoothly rather than snapping straight.
        const V3 own = root_ + rel_[kAnkle[f]];
        if (release_age_[f] < 0) {
          release_gap_[f] = lock_[f] - own;
          release_age_[f] = 0;
        }
        leg_ik(f, released(f, own) - root_, rel_[kKnee[f]] - rel_[kHip[f]],
               kPulledReach * (norm(off_[kKnee[f]]) + norm(off_[kAnkle[f]])));
        releasing_[f] = release_age_[f] < kLandEase;
      }
      // A free foot that a lowered pelvis pushed into the floor is lifted onto it.
      const double under = kToeClearance - root_.y - std::min(rel_[kAnkle[f]].y, rel_[kToe[f]].y);
      if (!planted_[f] && under > 0) leg_ik(f, rel_[kAnkle[f]] + V3{0, under, 0}, rel_[kKnee[f]] - rel_[kHip[f]]);
    }
    for (int j = 0; j < J; ++j) pos_[j] = root_ + rel_[j];
    for (int f = 0; f < 2; ++f) {
      land_age_[f] += 1 / kFps;
      release_age_[f] += 1 / kFps;
    }
  }

  // 1 at the frame a foot is planted, easing to 0 over kLandEase.
  double landing(int f) const { return 1 - smootherstep(land_age_[f] / kLandEase); }
  V3 planted_target(int f) const { return lock_[f] + landing(f) * land_gap_[f]; }
  V3 released(int f, V3 own) const {
    return own + (1 - smootherstep(release_age_[f] / kLandEase)) * release_gap_[f];
  }

  const std::vector<Plan>& plans_;
  const std::array<V3, J>& off_;
  const std::array<Sway, J>& sway_;
  double heading_ = 0, takeoff_height_ = 0;
  V3 root_, velocity_;
  std::array<V3, J> rel_, pos_;
  std::array<Quat, 2> foot_rot_;
  std::array<double, 2> foot_yaw_{};
  std::array<bool, 2> planted_{false, false};
  std::array<V3, 2> lock_;
  std::array<V3, 2> release_gap_{};     // lock minus own ankle at a lift-off
  std::array<double, 2> release_age_{}; // seconds since the lift-off
  std::array<Quat, 2> release_rot_;     // the foot's rotation at the lift-off
  std::array<V3, 2> lock_shift_{};  // pelvis offset from a lock that a run left apart from standing
  std::array<bool, 2> releasing_{false, false};
  std::array<V3, 2> land_gap_{};        // shown ankle minus its lock at the landing
  std::array<Quat, 2> land_rot_;        // the foot's rotation at the landing
  std::array<double, 2> land_age_{1e9, 1e9};  // seconds since the landing
  bool airborne_ = false;
  double reach_drop_ = 0;  // m: the pelvis lowered for planted legs' reach
  double touchdown_gap_ = 0, touchdown_age_ = 1e9;  // pelvis above its standing height at a touchdown
  int anchor_ = -1;
  Stand stand_;
};

struct LabelEntry {
  const char* name;
  const char* key;
};
const std::vector<LabelEntry>& label_table() {
  static const std::vector<LabelEntry> table = {
      {"walk forward", "walk forward"}, {"walk backward", "walk backward"},
      {"walk sideways", "walk sideways"}, {"walk in circle", "walk circle"},
      {"turn left", "turn left"}, {"turn right", "turn right"}, {"jog", "jog"}, {"run", "run"},
      {"jump", "jump"}, {"jump forward", "jump forward"}, {"hop", "hop"}, {"squat", "squat"},
      {"sit down", "sit down"}, {"stand up", "stand up"}, {"kick", "kick"}, {"punch", "punch"},
      {"wave left hand", "wave left hand"}, {"wave right hand", "wave right hand"},
      {"wave both hands", "wave both hand"}, {"raise left hand", "raise left hand"},
      {"raise right hand", "raise right hand"}, {"raise both hands", "raise both hand"},
      {"clap", "clap"}, {"bow", "bow"}, {"spin", "spin"}, {"side step", "step"},
      {"stretch arms", "stretch arm"}, {"pick up", "pick up"}, {"throw", "throw"},
  };
  return table;
}

}  // namespace

uint64_t clip_seed(uint64_t seed, uint64_t index) {
  uint64_t z = seed * 0x9E3779B97F4A7C15ull + index + 0x632BE59BD9B4E019ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

const std::vector<std::string>& synth_label_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const auto& e : label_table()) out.push_back(e.name);
    return out;
  }();
  return names;
}

std::string synth_label_key(const std::string& label) {
  for (const auto& e : label_table())
    if (label == e.name) return e.key;
  return label;
}

const char* side_name(Side side) {
  static const char* names[3] = {"left", "right", "both"};
  return names[static_cast<int>(side)];
}

bool can_use_both(SynthAction kind) {
  return kind == SynthAction::wave || kind == SynthAction::raise || kind == SynthAction::punch;
}

std::vector<std::string> action_labels(const ActionInstance& action) {
  const std::string side = side_name(action.side);
  switch (action.kind) {
    case SynthAction::walk_forward: return {"walk forward"};
    case SynthAction::walk_backward: return {"walk backward"};
    case SynthAction::walk_sideways: return {"walk sideways"};
    case SynthAction::walk_circle: return {"walk in circle"};
    case SynthAction::turn: return {"turn " + side};
    case SynthAction::jog: return {"jog"};
    case SynthAction::run: return {"run"};
    case SynthAction::jump: return {"jump"};
    case SynthAction::jump_forward: return {"jump forward"};
    case SynthAction::hop: return {"hop"};
    case SynthAction::squat: return {"squat"};
    case SynthAction::sit_stand: return {"sit down", "stand up"};
    case SynthAction::kick: return {"kick"};
    case SynthAction::punch: return {"punch"};
    case SynthAction::wave: return {action.side == Side::both ? "wave both hands" : "wave " + side + " hand"};
    case SynthAction::raise: return {action.side == Side::both ? "raise both hands" : "raise " + side + " hand"};
    case SynthAction::clap: return {"clap"};
    case SynthAction::bow: return {"bow"};
    case SynthAction::spin: return {"spin"};
    case SynthAction::side_step: return {"side step"};
    case SynthAction::stretch: return {"stretch arms"};
    case SynthAction::pick_up: return {"pick up"};
    case SynthAction::throw_: return {"throw"};
    case SynthAction::count: break;
  }
  fail(Status::internal, "synth: no such action");
}

SynthClip synthesize_clip(uint64_t seed, uint64_t index, const SynthOptions& options) {
  require(options.min_frames >= 28 && options.min_frames <= options.max_frames,
          "synth: need 28 <= min_frames <= max_frames, got " + std::to_string(options.min_frames) +
              ".." + std::to_string(options.max_frames));
  std::mt19937_64 rng(clip_seed(seed, index));
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<ActionInstance> actions;
  const int frames = std::uniform_int_distribution<int>(options.min_frames, options.max_frames)(rng);
  const double duration = frames / kFps;

  // Segments of at least 1.4 s; the rest of the time is shared out at random.
  const double min_segment = 1.4;
  const int most = std::clamp(static_cast<int>(duration / min_segment), 1, 3);
  const int count = std::uniform_int_distribution<int>(1, most)(rng);
  std::vector<double> weights(count);
  double total = 0;
  for (double& w : weights) total += (w = 0.5 + uni(rng));
  const double spare = std::max(0.0, duration - min_segment * count);
  double start = 0;
  int previous = -1;
  for (int i = 0; i < count; ++i) {
    ActionInstance a;
    a.start = start;
    a.duration = i + 1 == count ? duration - start : std::min(duration, min_segment) + spare * weights[i] / total;
    std::vector<int> fits;
    for (int k = 0; k < kSynthActionCount; ++k)
      if (k != previous && min_duration(static_cast<SynthAction>(k)) <= a.duration + 1e-6) fits.push_back(k);
    a.kind = static_cast<SynthAction>(fits[std::uniform_int_distribution<size_t>(0, fits.size() - 1)(rng)]);
    a.side = static_cast<Side>(std::uniform_int_distribution<int>(0, can_use_both(a.kind) ? 2 : 1)(rng));
    for (double& x : a.vary) x = uni(rng);
    actions.push_back(a);
    previous = static_cast<int>(a.kind);
    start += a.duration;
  }

  return animate_actions(actions, frames, rng());
}

SynthClip animate_actions(const std::vector<ActionInstance>& actions, int frames, uint64_t body_seed) {
  require(!actions.empty() && frames > 0, "synth: animate_actions needs actions and frames");
  std::mt19937_64 rng(body_seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  // Body: overall scale (1.55-1.89 m tall), proportions of the legs, trunk, arms, hips and
  // shoulders (+-6 %, +-10 % for the widths), and per-bone jitter shared by mirrored bones.
  const auto& mirror = smpl22().mirror;
  const double scale = 0.9 + 0.2 * uni(rng);
  std::array<double, J> jitter;
  for (int j = 0; j < J; ++j) jitter[j] = 0.96 + 0.08 * uni(rng);
  const double legs = 0.94 + 0.12 * uni(rng), trunk = 0.94 + 0.12 * uni(rng), arms = 0.94 + 0.12 * uni(rng);
  const double hips = 0.9 + 0.2 * uni(rng), shoulders = 0.9 + 0.2 * uni(rng);
  std::array<double, J> proportion;
  proportion.fill(1);
  for (int j : {4, 5, 7, 8}) proportion[j] = legs;
  for (int j : {3, 6, 9, 12}) proportion[j] = trunk;
  for (int j : {18, 19, 20, 21}) proportion[j] = arms;
  for (int j : {1, 2}) proportion[j] = hips;
  for (int j : {13, 14, 16, 17}) proportion[j] = shoulders;
  std::array<V3, J> offsets;
  for (int j = 0; j < J; ++j)
    offsets[j] = scale * proportion[j] * std::min(jitter[j], jitter[mirror[j]]) * kRest[j];
  std::array<Sway, J> sway{};
  for (int j : {3, 6, 9, 12, 15, 13, 14, 16, 17, 18, 19})
    for (int k = 0; k < 3; ++k) {
      sway[j].amp[k] = 0.03 * uni(rng);
      sway[j].hz[k] = 0.15 + 0.5 * uni(rng);
      sway[j].phase[k] = 2 * kPi * uni(rng);
    }

  // How this subject moves in every gait of the clip.
  Style style;
  style.arm = 0.6 + 0.8 * uni(rng);
  style.elbow = 0.7 + 0.8 * uni(rng);
  style.arm_out = 0.12 * uni(rng);
  style.bob = 0.6 + 0.8 * uni(rng);
  style.lean = 0.06 * (uni(rng) - 0.3);
  style.clearance = 0.8 + 0.4 * uni(rng);
  style.roll = 0.7 + 0.6 * uni(rng);
  style.pelvis = 0.5 + uni(rng);
  style.cadence = 0.95 + 0.1 * uni(rng);
  style.stride = 0.93 + 0.14 * uni(rng);

  SynthClip clip;
  clip.actions = actions;
  std::vector<Plan> plans;
  for (const auto& a : actions) plans.push_back(make_plan(a, style));
  Animator(plans, offsets, sway).run(frames, clip);
  return clip;
}

}  // namespace coamd::data
