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
double frac(double x) { return x - std::floor(x); }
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
  double heading_rate = 0;             // rad/s, > 0 turns towards the subject's left
  double lift = 0;                     // height of the lowest foot above the floor (flight)
  std::array<bool, 2> contact{true, true};  // feet that should be planted when they reach the floor
  std::array<double, 2> flat{1, 1};    // weight of a level foot (world orientation) over the ankle's
  bool flight_velocity_set = false;    // in flight: move with this body-frame velocity, else keep
  double flight_vx = 0, flight_vz = 0; // the velocity of the last frames
};

Pose blend(const Pose& p, const Pose& q, double w) {
  Pose r = w < 0.5 ? p : q;
  for (int j = 0; j < J; ++j)
    for (int k = 0; k < 3; ++k) r.a[j][k] = lerp(p.a[j][k], q.a[j][k], w);
  r.heading_rate = lerp(p.heading_rate, q.heading_rate, w);
  r.lift = lerp(p.lift, q.lift, w);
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

struct Gait {
  double cadence = 1, amp = 0.3, dir = 0, width = 0.03, knee_swing = 1, knee_stance = 0.12;
  double duty = 0.6, arm = 0.3, elbow = 0.25, lean = 0.04, phase0 = 0;
  double steps_end = -1;  // > 0: the stepping fades out after this time (side step)
};

struct Flight {
  double t0, t1, vz;  // both feet off the floor in [t0, t1], forward velocity vz
};

enum class Heading { none, constant, bump };

// An action instance made concrete: a gait or a keyframe track, plus flights, a lifted foot and a
// heading profile.
struct Plan {
  ActionInstance action;
  bool is_gait = false;
  Gait gait;
  Track track;
  std::vector<Flight> flights;
  int lifted = -1;  // foot kept off the floor in [lifted_t0, lifted_t1]
  double lifted_t0 = 0, lifted_t1 = 0;
  Heading heading = Heading::none;
  double heading_total = 0;
  // A one-shot action longer than it needs plays for `active` seconds from `shift`, standing
  // before and after.
  double shift = 0, active = 0;
};

Pose eval_gait(const Gait& g, double tau) {
  Pose p;
  p.a = stand_pose();
  const double env =
      g.steps_end > 0 ? 1 - smoothstep((tau - g.steps_end) / 0.4) : 1.0;
  const double phase_l = frac(g.cadence * tau + g.phase0);
  bool any_stance = false;
  for (int f = 0; f < 2; ++f) {
    const double s = f == 0 ? phase_l : frac(phase_l + 0.5);
    double sweep, knee, toe_down = 0;
    const bool stance = s < g.duty;
    if (stance) {
      sweep = g.amp * (1 - 2 * s / g.duty);
      knee = g.knee_stance * std::sin(kPi * s / g.duty);
      p.flat[f] = 1;
    } else {
      // The swing starts and ends at the stance's speed, so the foot lands without sliding.
      const double u = (s - g.duty) / (1 - g.duty);
      const double m = -2 * g.amp * (1 - g.duty) / g.duty;
      sweep = hermite(-g.amp, g.amp, m, m, u);
      // The knee bends early in the swing so the foot leaves the floor at once.
      knee = g.knee_swing * std::sin(kPi * std::pow(u, 0.6));
      toe_down = 0.3 * std::sin(kPi * std::min(1.0, 2 * u));
      p.flat[f] = 1 - 0.85 * std::sin(kPi * u);
    }
    any_stance = any_stance || stance;
    p.contact[f] = stance || env < 0.5;
    sweep *= env;
    knee = lerp(0.04, knee, env);
    const double flex = sweep * std::cos(g.dir);
    const double abduct = side_sign(f) * sweep * std::sin(g.dir) + g.width;
    set_leg(p.a, f, flex, abduct, knee);
    p.a[kAnkle[f]] = {flex - knee + toe_down * env, 0, 0};
    // Arms swing against the leg of the other side.
    set_arm(p.a, 1 - f, g.arm * sweep * std::cos(g.dir), 0.10, 0, lerp(0.2, g.elbow, env));
  }
  set_spine(p.a, g.lean * env, 0.15 * g.arm * std::sin(2 * kPi * phase_l) * env);
  if (!any_stance) {
    // Both feet in swing (jog, run): a ballistic hop between the stances.
    const double flight = (0.5 - g.duty) / g.cadence;
    const double start = phase_l < 0.5 ? g.duty : 0.5 + g.duty;
    const double v = std::clamp((phase_l - start) / (0.5 - g.duty), 0.0, 1.0);
    p.lift = kGravity * flight * flight / 8 * 4 * v * (1 - v) * env;
  }
  return p;
}

Pose eval_plan(const Plan& plan, double tau) {
  Pose p = plan.is_gait ? eval_gait(plan.gait, tau) : Pose{};
  tau -= plan.shift;
  if (!plan.is_gait) p.a = plan.track.eval(tau);
  const double d = plan.active;
  if (plan.heading == Heading::constant) {
    p.heading_rate = plan.heading_total / d;
  } else if (plan.heading == Heading::bump && tau >= 0 && tau <= d) {
    p.heading_rate = plan.heading_total * kPi / (2 * d) * std::sin(kPi * tau / d);
  }
  if (plan.lifted >= 0 && tau > plan.lifted_t0 && tau < plan.lifted_t1) {
    p.contact[plan.lifted] = false;
    p.flat[plan.lifted] = 0.5;
  }
  for (const Flight& f : plan.flights) {
    if (tau <= f.t0 || tau >= f.t1) continue;
    const double tf = f.t1 - f.t0, v = (tau - f.t0) / tf;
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

// A starting phase with the left foot in its stance, so a clip that starts with this gait starts
// on the floor and its speed is known before any flight.
double stance_phase(const Gait& g, double u) { return 0.8 * g.duty * u; }

Gait walk_gait(const std::array<double, 8>& v) {
  Gait g;
  g.cadence = 0.8 + 0.25 * v[0];
  g.amp = 0.30 + 0.12 * v[1];
  g.knee_swing = 0.85 + 0.3 * v[2];
  g.arm = 0.25 + 0.25 * v[3];
  g.phase0 = stance_phase(g, v[7]);
  return g;
}

// Keyframes of the jump family: crouch, take-off, flight, landing, recovery, centred in its slot.
void add_jump(Plan& plan, double slot0, double slot, double height, double distance, int stance_only) {
  const Angles stand = stand_pose();
  const double tf = std::sqrt(8 * height / kGravity);
  const double crouch = stance_only >= 0 ? 0.18 : 0.35, push = stance_only >= 0 ? 0.08 : 0.12;
  const double land = stance_only >= 0 ? 0.15 : 0.25, recover = stance_only >= 0 ? 0.12 : 0.3;
  const double total = crouch + push + tf + land + recover;
  const double t0 = slot0 + std::max(0.0, (slot - total) / 2);
  Angles base = plan.track.end() > 0 ? plan.track.eval(plan.track.end()) : stand;
  auto legs = [&](double hip, double knee, double arm_flex) {
    Angles a = base;
    for (int f = 0; f < 2; ++f) {
      if (f == 1 - stance_only && stance_only >= 0) continue;  // the raised leg of a hop stays
      set_leg(a, f, hip, 0.02, knee);
    }
    if (stance_only < 0)
      for (int f = 0; f < 2; ++f) set_arm(a, f, arm_flex, 0.15, 0, 0.4);
    set_spine(a, 0.5 * hip);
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
  plan.flights.push_back({t0 + crouch + push, t0 + crouch + push + tf, distance / tf});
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
    case SynthAction::hop: case SynthAction::turn: case SynthAction::spin:
    case SynthAction::wave: case SynthAction::clap: return 1.5;
    default: return 1.4;
  }
}

Plan make_plan(const ActionInstance& action) {
  Plan plan;
  plan.action = action;
  const auto& v = action.vary;
  plan.active = std::min(action.duration, max_duration(action.kind));
  plan.shift = (action.duration - plan.active) * v[6];
  const double d = plan.active;
  const Angles stand = stand_pose();
  const double turn_sign = action.side == Side::right ? -1.0 : 1.0;
  auto gait = [&](const Gait& g) {
    plan.is_gait = true;
    plan.gait = g;
  };
  // A one-shot action: stand, the key poses at the given times, stand again.
  auto keys = [&](std::initializer_list<std::pair<double, Angles>> list) {
    plan.track.key(0, stand);
    for (const auto& [t, a] : list) plan.track.key(t, a);
    plan.track.key(d, stand);
  };
  switch (action.kind) {
    case SynthAction::walk_forward: gait(walk_gait(v)); break;
    case SynthAction::walk_backward: {
      Gait g = walk_gait(v);
      g.dir = kPi;
      g.amp = 0.20 + 0.08 * v[1];
      g.duty = 0.62;
      g.arm = 0.12;
      g.lean = -0.02;
      gait(g);
      break;
    }
    case SynthAction::walk_sideways:
    case SynthAction::side_step: {
      Gait g = walk_gait(v);
      g.dir = turn_sign * kPi / 2;
      g.amp = 0.10 + 0.05 * v[1];
      g.width = 0.06 + 0.03 * v[2];
      g.knee_swing = 0.45 + 0.15 * v[2];
      g.arm = 0.05;
      g.lean = 0.02;
      if (action.kind == SynthAction::side_step) {
        g.phase0 = 0;
        g.steps_end = std::min(d - 0.5, (1 + (v[3] > 0.5)) / g.cadence);
      }
      gait(g);
      break;
    }
    case SynthAction::walk_circle:
      gait(walk_gait(v));
      plan.heading = Heading::constant;
      plan.heading_total = turn_sign * 2 * kPi * (0.6 + 0.5 * v[4]);
      break;
    case SynthAction::turn: {
      Gait g = walk_gait(v);
      if (v[5] < 0.35) g.amp = 0.06;  // turning on the spot
      gait(g);
      plan.heading = Heading::bump;
      plan.heading_total = turn_sign * (kPi / 2 + kPi / 2 * v[4]);
      break;
    }
    case SynthAction::spin: {
      Gait g = walk_gait(v);
      g.cadence = 2.0 + 0.5 * v[0];
      g.amp = 0.04;
      g.knee_swing = 0.6;
      g.duty = 0.55;
      g.arm = 0.05;
      gait(g);
      plan.heading = Heading::bump;
      plan.heading_total = turn_sign * 2 * kPi * (0.9 + 0.2 * v[4]);
      break;
    }
    case SynthAction::jog:
    case SynthAction::run: {
      const bool run = action.kind == SynthAction::run;
      Gait g;
      g.cadence = run ? 1.4 + 0.2 * v[0] : 1.25 + 0.15 * v[0];
      g.amp = run ? 0.45 + 0.12 * v[1] : 0.34 + 0.1 * v[1];
      g.knee_swing = run ? 1.7 + 0.3 * v[2] : 1.3 + 0.3 * v[2];
      g.knee_stance = 0.3;
      g.duty = run ? 0.38 : 0.45;
      g.arm = run ? 0.7 : 0.45;
      g.elbow = run ? 1.5 : 1.4;
      g.lean = run ? 0.2 : 0.1;
      g.phase0 = stance_phase(g, v[7]);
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
      const int n = std::max(1, static_cast<int>((d - 0.8) / 0.85));
      const double slot = (d - 0.8) / n;
      const double height = 0.04 + 0.04 * v[1];
      for (int i = 0; i < n; ++i) add_jump(plan, 0.4 + i * slot, slot, height, 0.3 * v[4], stance);
      plan.track.key(d - 0.4, up);
      plan.track.key(d, stand);
      plan.lifted = raised;
      plan.lifted_t0 = 0.1;
      plan.lifted_t1 = d - 0.1;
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
      const int n = 2 + static_cast<int>(3 * v[3]);
      const double t0 = 0.35, each = std::max(0.25, (d - 0.7) / n);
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
      const double each = (d - 0.85) / n;
      for (int i = 0; i < n; ++i) {
        plan.track.key(0.4 + (i + 0.25) * each, pose(swing));
        plan.track.key(0.4 + (i + 0.75) * each, pose(-swing));
      }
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

class Animator {
 public:
  Animator(const std::vector<Plan>& plans, const std::array<V3, J>& offsets,
           const std::array<Sway, J>& sway)
      : plans_(plans), off_(offsets), sway_(sway) {}

  void run(int frames, SynthClip& clip) {
    clip.motion.frames = frames;
    clip.motion.joints = J;
    clip.motion.xyz.assign(static_cast<size_t>(frames) * J * 3, 0.f);
    clip.contact.assign(frames, {false, false});
    for (int t = 0; t < frames; ++t) {
      step(t / kFps, t == 0);
      for (int j = 0; j < J; ++j) {
        float* out = clip.motion.at(t, j);
        out[0] = static_cast<float>(pos_[j].x);
        out[1] = static_cast<float>(pos_[j].y);
        out[2] = static_cast<float>(pos_[j].z);
      }
      clip.contact[t] = planted_;
    }
  }

 private:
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
    for (int j = 0; j < J; ++j)
      for (int k = 0; k < 3; ++k)
        p.a[j][k] += sway_[j].amp[k] * std::sin(2 * kPi * sway_[j].hz[k] * t + sway_[j].phase[k]);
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
          global[j] = planted_[f] ? level : nlerp(global[j], level, p.flat[f]);
          foot_rot_[f] = global[j];
        }
    }
  }

  // Moves the leg's knee and ankle so the ankle reaches `target` (relative to the root), keeping
  // the bone lengths and the knee's bending plane.
  void leg_ik(int f, V3 target) {
    const int hip = kHip[f], knee = kKnee[f], ankle = kAnkle[f], toe = kToe[f];
    const double l1 = norm(off_[knee]), l2 = norm(off_[ankle]);
    const V3 to = target - rel_[hip];
    double d = norm(to);
    const V3 u = (1 / std::max(d, 1e-9)) * to;
    d = std::clamp(d, std::abs(l1 - l2) + 1e-6, (l1 + l2) * (1 - 1e-6));
    V3 pole = rel_[knee] - rel_[hip];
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
    if (!first) heading_ += p.heading_rate / kFps;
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
    } else {
      root_.y = standing + p.lift;
      takeoff_height_ = standing;
    }

    // Feet stay planted while the action wants them down; a foot is planted when it reaches the
    // floor flat (toe and ankle low).
    const double ankle_flat = kToeClearance - off_[kToe[0]].y;
    std::array<bool, 2> newly{false, false};
    for (int f = 0; f < 2; ++f) {
      if (!p.contact[f]) {
        if (planted_[f]) {
          releasing_[f] = true;
          release_[f] = lock_[f];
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
      root.x = lock_[anchor_].x - rel_[kAnkle[anchor_]].x;
      root.z = lock_[anchor_].z - rel_[kAnkle[anchor_]].z;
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
        releasing_[f] = false;
        lock_[f] = root_ + rel_[kAnkle[f]];
        lock_[f].y = ankle_flat;
        foot_yaw_[f] = std::atan2(2 * (foot_rot_[f].w * foot_rot_[f].y + foot_rot_[f].x * foot_rot_[f].z),
                                  1 - 2 * (foot_rot_[f].x * foot_rot_[f].x + foot_rot_[f].y * foot_rot_[f].y));
        foot_rot_[f] = axis_angle(1, foot_yaw_[f]);
        if (anchor_ < 0) anchor_ = f;
      }
    // A leg out of reach of its planted foot lowers the pelvis rather than dragging the foot.
    for (int f = 0; f < 2; ++f)
      if (planted_[f]) {
        const V3 to = lock_[f] - (root_ + rel_[kHip[f]]);
        const double reach = 0.999 * (norm(off_[kKnee[f]]) + norm(off_[kAnkle[f]]));
        const double across2 = to.x * to.x + to.z * to.z;
        if (across2 < reach * reach && dot(to, to) > reach * reach)
          root_.y = lock_[f].y + std::sqrt(reach * reach - across2) - rel_[kHip[f]].y;
      }
    for (int f = 0; f < 2; ++f) {
      if (planted_[f]) {
        leg_ik(f, lock_[f] - root_);
      } else if (releasing_[f]) {
        // A lifted foot eases from where the IK held it back to its own kinematics.
        const V3 own = root_ + rel_[kAnkle[f]];
        release_[f] = release_[f] + 0.3 * (own - release_[f]);
        releasing_[f] = norm(own - release_[f]) > 1e-3;
        leg_ik(f, release_[f] - root_);
      }
      // A free foot that a lowered pelvis pushed into the floor is lifted onto it.
      const double under = kToeClearance - root_.y - std::min(rel_[kAnkle[f]].y, rel_[kToe[f]].y);
      if (!planted_[f] && under > 0) leg_ik(f, rel_[kAnkle[f]] + V3{0, under, 0});
    }
    for (int j = 0; j < J; ++j) pos_[j] = root_ + rel_[j];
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
  std::array<V3, 2> lock_, release_;
  std::array<bool, 2> releasing_{false, false};
  int anchor_ = -1;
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
  // Body: overall scale and per-bone jitter shared by mirrored bones.
  const auto& mirror = smpl22().mirror;
  const double scale = 0.9 + 0.2 * uni(rng);
  std::array<double, J> jitter;
  for (int j = 0; j < J; ++j) jitter[j] = 0.96 + 0.08 * uni(rng);
  std::array<V3, J> offsets;
  for (int j = 0; j < J; ++j) offsets[j] = scale * std::min(jitter[j], jitter[mirror[j]]) * kRest[j];
  std::array<Sway, J> sway{};
  for (int j : {3, 6, 9, 12, 15, 13, 14, 16, 17, 18, 19})
    for (int k = 0; k < 3; ++k) {
      sway[j].amp[k] = 0.03 * uni(rng);
      sway[j].hz[k] = 0.15 + 0.5 * uni(rng);
      sway[j].phase[k] = 2 * kPi * uni(rng);
    }

  SynthClip clip;
  clip.actions = actions;
  std::vector<Plan> plans;
  for (const auto& a : actions) plans.push_back(make_plan(a));
  Animator(plans, offsets, sway).run(frames, clip);
  return clip;
}

}  // namespace coamd::data
