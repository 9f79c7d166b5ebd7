// Gait of the procedural animator: feet continuous in position and velocity through every contact
// change of every locomotion action, alone and cross-faded with other actions; no one-frame spikes;
// walk and run knees accelerate within Bandai-2's range in all but a few frames, and strike bent
// about as much as Bandai-2's.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "data/animator.h"
#include "eval/kinematics.h"

namespace coamd::data {
namespace {

constexpr double kFps = 20.0;
// Bounds near a contact change (the frame steps into and out of it), from Bandai-2 with the
// contact rule of eval/kinematics.h: the ankles and toes there move at most 3.2 m/s in walks and
// 3.9 m/s in runs (p99 2.2 / 2.6), and accelerate at most 61 / 84 m/s^2 (p99 40 / 56).
constexpr double kMaxContactSpeed = 4.0;   // m/s
constexpr double kMaxContactAccel = 90.0;  // m/s^2
constexpr int kKnee[2] = {4, 5};  // left, right

const SynthAction kLocomotion[] = {SynthAction::walk_forward, SynthAction::walk_backward,
                                   SynthAction::walk_sideways, SynthAction::walk_circle,
                                   SynthAction::turn,          SynthAction::jog,
                                   SynthAction::run,           SynthAction::jump,
                                   SynthAction::jump_forward,  SynthAction::spin};

double step(const Motion& m, int joint, int t) {  // |p[t+1] - p[t]| in metres
  const float *a = m.at(t, joint), *b = m.at(t + 1, joint);
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}
double second(const Motion& m, int joint, int t) {  // |p[t+1] - 2 p[t] + p[t-1]| in metres
  double s = 0;
  for (int x = 0; x < 3; ++x) {
    const double d = m.at(t + 1, joint)[x] - 2.0 * m.at(t, joint)[x] + m.at(t - 1, joint)[x];
    s += d * d;
  }
  return std::sqrt(s);
}

// Checks every contact change of the clip and counts them.
void check_contact_changes(const SynthClip& clip, const std::string& what, int& changes) {
  const Motion& m = clip.motion;
  changes = 0;
  for (int f = 0; f < 2; ++f)
    for (int t = 1; t < m.frames; ++t) {
      if (clip.contact[t][f] == clip.contact[t - 1][f]) continue;
      ++changes;
      for (int joint : {eval::kFootAnkle[f], eval::kFootToe[f]}) {
        for (int u = std::max(0, t - 1); u <= std::min(m.frames - 2, t); ++u)
          ASSERT_LT(step(m, joint, u) * kFps, kMaxContactSpeed)
              << what << ": joint " << joint << " jumps at frame " << u << " (contact change at " << t << ")";
        for (int u = std::max(1, t - 1); u <= std::min(m.frames - 2, t + 1); ++u)
          ASSERT_LT(second(m, joint, u) * kFps * kFps, kMaxContactAccel)
              << what << ": joint " << joint << " changes velocity at frame " << u << " (contact change at " << t << ")";
      }
    }
}

// The synth seed of a test run: --gtest_random_seed=N draws other clips (sweep it to exercise the
// generator); without the flag (gtest would take the clock) the seed is 5, so CI runs are repeatable.
uint64_t synth_seed() {
  if (GTEST_FLAG_GET(random_seed) == 0) return 5;
  return static_cast<uint64_t>(::testing::UnitTest::GetInstance()->random_seed());
}

ActionInstance action(SynthAction kind, Side side, double start, double duration, std::mt19937_64& rng) {
  ActionInstance a;
  a.kind = kind;
  a.side = side;
  a.start = start;
  a.duration = duration;
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  for (double& x : a.vary) x = uni(rng);
  return a;
}

TEST(SynthGait, FeetContinuousAtEveryContactChangeOfEveryLocomotionAction) {
  SCOPED_TRACE("synth seed " + std::to_string(synth_seed()));
  std::mt19937_64 rng(11 + 1000 * synth_seed());
  for (SynthAction kind : kLocomotion)
    for (Side side : {Side::left, Side::right})
      for (int draw = 0; draw < 3; ++draw) {
        const ActionInstance a = action(kind, side, 0, 6.0, rng);
        const SynthClip clip = animate_actions({a}, 120, rng());
        const std::string what = action_labels(clip.actions[0])[0] + " draw " + std::to_string(draw);
        int changes = 0;
        check_contact_changes(clip, what, changes);
        if (::testing::Test::HasFatalFailure()) return;
        if (kind != SynthAction::jump && kind != SynthAction::jump_forward)
          EXPECT_GE(changes, 4) << what << ": a gait lifts and plants its feet";
      }
}

TEST(SynthGait, FeetContinuousThroughCrossFadesBetweenActions) {
  SCOPED_TRACE("synth seed " + std::to_string(synth_seed()));
  std::mt19937_64 rng(12 + 1000 * synth_seed());
  const SynthAction others[] = {SynthAction::wave, SynthAction::squat, SynthAction::raise, SynthAction::clap};
  for (SynthAction kind : kLocomotion) {
    // Locomotion after locomotion, and locomotion between upper-body actions.
    const SynthAction next = kLocomotion[std::uniform_int_distribution<int>(0, 9)(rng)];
    const SynthAction other = others[std::uniform_int_distribution<int>(0, 3)(rng)];
    // One draw per statement: the order of a call's arguments is unspecified.
    std::vector<ActionInstance> pair, between;
    pair.push_back(action(kind, Side::left, 0, 3.0, rng));
    pair.push_back(action(next, Side::right, 3.0, 3.0, rng));
    between.push_back(action(other, Side::left, 0, 2.5, rng));
    between.push_back(action(kind, Side::right, 2.5, 3.0, rng));
    between.push_back(action(other, Side::right, 5.5, 2.5, rng));
    const std::vector<ActionInstance> mixes[] = {pair, between};
    for (const auto& actions : mixes) {
      const int frames = static_cast<int>(std::lround((actions.back().start + actions.back().duration) * kFps));
      const uint64_t body = rng();
      const SynthClip clip = animate_actions(actions, frames, body);
      std::string what;
      for (const auto& a : clip.actions) what += action_labels(a)[0] + " / ";
      int changes = 0;
      check_contact_changes(clip, what, changes);
      if (::testing::Test::HasFatalFailure()) return;
    }
  }
}

// Knee accelerations of walks and runs against Bandai-2's 99.9th percentile of each knee's
// acceleration (eval/kinematics.h): 25-26 m/s^2 in walks, 42-45 in runs. Pooled over 64 clips per
// seed, under seeds 1..80: walks exceeded it in 2.0-6.6 % of frames before their swing lifted
// earlier, 0.4-3.4 % since; runs in 6.1-14.8 % before their push-off turned at up to 12 rad/s (was 5)
// and their swing lift was lowered, 0.7-4.0 % since, 0.03-1.8 % since they push off further onto
// the toe with a lower bob (walks 0.2-3.1 %). Bandai-2 itself: 0.2 % per knee.
TEST(SynthGait, KneesAccelerateLikeMotionCaptureInWalksAndRuns) {
  SCOPED_TRACE("synth seed " + std::to_string(synth_seed()));
  std::mt19937_64 rng(13 + 1000 * synth_seed());
  struct Limit {
    SynthAction kind;
    double accel, share;  // m/s^2, share of frames
  };
  for (const Limit& limit : {Limit{SynthAction::walk_forward, 26.0, 0.04}, Limit{SynthAction::run, 45.0, 0.025}}) {
    int frames = 0, over = 0;
    for (int draw = 0; draw < 64; ++draw) {
      const ActionInstance a = action(limit.kind, draw % 2 ? Side::right : Side::left, 0, 6.0, rng);
      const SynthClip clip = animate_actions({a}, 120, rng());
      const auto k = eval::clip_kinematics(clip.motion, kFps);
      const auto &left = k.accel[kKnee[0]], &right = k.accel[kKnee[1]];
      for (size_t t = 0; t < left.size(); ++t) over += std::max(left[t], right[t]) > limit.accel;
      frames += static_cast<int>(left.size());
    }
    const std::string what = action_labels(ActionInstance{limit.kind})[0];
    EXPECT_LE(static_cast<double>(over) / frames, limit.share)
        << what << ": frames with a knee accelerating faster than " << limit.accel << " m/s^2";
  }
}

// Knee flexion at the strikes of eval/kinematics' contact rule (0 straight): Bandai-2's median is
// 28 degrees in walks (p10-p90 19-41) and 41 in runs (31-51). Pooled over 64 clips per seed, under
// seeds 1..80: walks' median was 42.5-47.0 while the pelvis sank below the legs' reach at every
// double support, now 27.8-29.6; runs' 43.5-45.6, now 43.1-44.8.
TEST(SynthGait, WalksStrikeWithTheKneeNearlyStraight) {
  SCOPED_TRACE("synth seed " + std::to_string(synth_seed()));
  std::mt19937_64 rng(14 + 1000 * synth_seed());
  struct Limit {
    SynthAction kind;
    double lo, hi;  // degrees
  };
  for (const Limit& limit : {Limit{SynthAction::walk_forward, 24.0, 33.0}, Limit{SynthAction::run, 35.0, 48.0}}) {
    std::vector<double> knees;
    for (int draw = 0; draw < 64; ++draw) {
      const ActionInstance a = action(limit.kind, draw % 2 ? Side::right : Side::left, 0, 6.0, rng);
      const auto k = eval::clip_kinematics(animate_actions({a}, 120, rng()).motion, kFps);
      knees.insert(knees.end(), k.strike_knees.begin(), k.strike_knees.end());
    }
    const std::string what = action_labels(ActionInstance{limit.kind})[0];
    ASSERT_GT(knees.size(), 64u * 4) << what << ": strikes";
    const double median = eval::percentile(knees, 50);
    EXPECT_GE(median, limit.lo) << what << ": median knee flexion at the strike (degrees)";
    EXPECT_LE(median, limit.hi) << what << ": median knee flexion at the strike (degrees)";
  }
}

TEST(SynthGait, NoOneFrameSpikesInGeneratedClips) {
  const uint64_t seed = synth_seed();
  for (int i = 0; i < 150; ++i) {
    const SynthClip clip = synthesize_clip(seed, i);
    const std::string what = "synth seed " + std::to_string(seed) + " clip " + std::to_string(i) + " (" +
                             action_labels(clip.actions[0])[0] + ")";
    const auto k = eval::clip_kinematics(clip.motion, kFps);
    EXPECT_EQ(k.spike_frames, 0) << what;
    int changes = 0;
    check_contact_changes(clip, what, changes);
    if (::testing::Test::HasFatalFailure()) return;
  }
}

}  // namespace
}  // namespace coamd::data
