// The procedural animator: determinism, rigid bones, feet on the floor and not sliding while
// planted, actions that move where their names say, and every action in a few hundred clips.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <set>

#include "data/animator.h"
#include "data/skeleton.h"
#include "runtime/error.h"
#include "synth_test.h"

namespace coamd::data {
namespace {

TEST(SynthAnimator, SameSeedSameBytesOtherSeedOtherMotion) {
  for (int i = 0; i < 5; ++i) {
    const SynthClip a = synthesize_clip(7, i), b = synthesize_clip(7, i);
    ASSERT_EQ(a.motion.xyz.size(), b.motion.xyz.size());
    EXPECT_EQ(0, std::memcmp(a.motion.xyz.data(), b.motion.xyz.data(), a.motion.xyz.size() * sizeof(float)));
    const SynthClip c = synthesize_clip(8, i);
    EXPECT_TRUE(c.motion.xyz != a.motion.xyz) << "clip " << i;
    const SynthClip d = synthesize_clip(7, i + 100);
    EXPECT_TRUE(d.motion.xyz != a.motion.xyz) << "clip " << i;
  }
}

TEST(SynthAnimator, LengthsCanonicalStartAndRigidBones) {
  const auto& parents = smpl22().parents;
  const SynthOptions options{40, 196};
  for (int i = 0; i < 60; ++i) {
    const SynthClip clip = synthesize_clip(1, i, options);
    const Motion& m = clip.motion;
    ASSERT_EQ(m.joints, 22);
    ASSERT_GE(m.frames, options.min_frames);
    ASSERT_LE(m.frames, options.max_frames);
    EXPECT_NEAR(m.at(0, 0)[0], 0.f, 1e-6);
    EXPECT_NEAR(m.at(0, 0)[2], 0.f, 1e-6);
    EXPECT_GT(m.at(0, 1)[0], m.at(0, 2)[0]) << "the subject's left hip is at +X at frame 0";
    for (int j = 1; j < 22; ++j) {
      const double rest = synth_test::distance(m.at(0, j), m.at(0, parents[j]));
      EXPECT_GT(rest, 0.03);
      for (int t = 1; t < m.frames; ++t)
        ASSERT_NEAR(synth_test::distance(m.at(t, j), m.at(t, parents[j])), rest, 1e-5)
            << "clip " << i << " joint " << j << " frame " << t;
    }
  }
}

TEST(SynthAnimator, FeetOnTheFloorAndStillWhilePlanted) {
  const synth_test::FootStats stats = synth_test::foot_stats(0, 300);
  std::printf("300 clips: %lld planted frames, lowest joint %.4f m, planted min foot y in [%.4f, %.4f] m,"
              " planted-foot drift max %.5f m (%lld of %lld contacts over 3 cm), grounded-foot slide max"
              " %.4f m/frame (mean %.5f, %.2f %% over 1 cm)\n",
              static_cast<long long>(stats.planted_frames), stats.lowest_joint, stats.planted_min_lo,
              stats.planted_min_hi, stats.max_drift, static_cast<long long>(stats.drifting),
              static_cast<long long>(stats.contacts), stats.max_slide, stats.mean_slide, 100 * stats.sliding);
  EXPECT_GT(stats.planted_frames, 10000);
  EXPECT_GE(stats.lowest_joint, -0.01) << "no joint goes through the floor";
  EXPECT_GE(stats.planted_min_lo, -0.01);
  // A foot that lands on its heel or pushes off from its toes has no joint on the floor: the
  // heel is below the ankle (ankle 6.5 cm up when flat; the toe up to 6 cm at a heel strike).
  EXPECT_LE(stats.planted_min_hi, 0.07);
  EXPECT_LT(stats.max_drift, 0.08) << "a planted foot moved more than 8 cm during its contact";
  EXPECT_LT(stats.drifting, stats.contacts / 50) << "more than 2 % of the contacts drift over 3 cm";
  // Heights alone cannot tell a sliding foot from one lifting off or touching down, so this bounds
  // the fraction of low-foot frames that move fast, and the mean.
  EXPECT_LT(stats.sliding, 0.05);
  EXPECT_LT(stats.mean_slide, 0.004);
}

ActionInstance one(SynthAction kind, Side side, double duration) {
  ActionInstance a;
  a.kind = kind;
  a.side = side;
  a.duration = duration;
  a.vary.fill(0.5);
  return a;
}

// Root displacement over a clip of one action, in the frame-0 facing (x = subject's left, z = ahead).
std::array<double, 2> travel(const SynthClip& clip) {
  const Motion& m = clip.motion;
  return {m.at(m.frames - 1, 0)[0] - m.at(0, 0)[0], m.at(m.frames - 1, 0)[2] - m.at(0, 0)[2]};
}

// Facing direction from the hips (left hip minus right hip, turned a quarter to the front).
double facing_angle(const Motion& m, int t) {
  const double ax = m.at(t, 1)[0] - m.at(t, 2)[0], az = m.at(t, 1)[2] - m.at(t, 2)[2];
  return std::atan2(-az, ax);  // 0 = facing +Z, > 0 turned towards +X
}

TEST(SynthAnimator, ActionsMoveTheWayTheirNamesSay) {
  const int frames = 100;
  auto run = [&](SynthAction kind, Side side) { return animate_actions({one(kind, side, 5.0)}, frames, 3); };
  const auto fwd = travel(run(SynthAction::walk_forward, Side::left));
  EXPECT_GT(fwd[1], 2.0) << "walk forward: about 1 m/s ahead";
  EXPECT_LT(std::abs(fwd[0]), 0.3);
  const auto back = travel(run(SynthAction::walk_backward, Side::left));
  EXPECT_LT(back[1], -1.0);
  const auto left = travel(run(SynthAction::walk_sideways, Side::left));
  EXPECT_GT(left[0], 0.5) << "sideways to the subject's left is +X";
  const auto right = travel(run(SynthAction::walk_sideways, Side::right));
  EXPECT_LT(right[0], -0.5);
  const auto run_fwd = travel(run(SynthAction::run, Side::left));
  EXPECT_GT(run_fwd[1], fwd[1] * 1.3) << "running is faster than walking";
  const SynthClip turn = run(SynthAction::turn, Side::left);
  EXPECT_GT(facing_angle(turn.motion, frames - 1), 1.2) << "turning left ends facing +X side";
  const SynthClip turn_r = run(SynthAction::turn, Side::right);
  EXPECT_LT(facing_angle(turn_r.motion, frames - 1), -1.2);
  const SynthClip squat = run(SynthAction::squat, Side::left);
  double lowest_pelvis = 1e9;
  for (int t = 0; t < frames; ++t) lowest_pelvis = std::min<double>(lowest_pelvis, squat.motion.at(t, 0)[1]);
  EXPECT_LT(lowest_pelvis, squat.motion.at(0, 0)[1] - 0.25) << "a squat lowers the pelvis";
  const SynthClip jump = run(SynthAction::jump_forward, Side::left);
  int airborne = 0;
  for (const auto& c : jump.contact) airborne += !c[0] && !c[1];
  EXPECT_GT(airborne, 4) << "a jump leaves the floor";
  EXPECT_GT(travel(jump)[1], 0.3);
  const SynthClip wave = run(SynthAction::wave, Side::right);
  double right_hand = -1e9, left_hand = -1e9;
  for (int t = 0; t < frames; ++t) {
    right_hand = std::max<double>(right_hand, wave.motion.at(t, 21)[1] - wave.motion.at(t, 15)[1]);
    left_hand = std::max<double>(left_hand, wave.motion.at(t, 20)[1] - wave.motion.at(t, 15)[1]);
  }
  EXPECT_GT(right_hand, 0.0) << "waving the right hand lifts it above the head";
  EXPECT_LT(left_hand, -0.3);
  // Sides of the legs: a right kick lifts the right foot, a hop on the left leg lifts the right one.
  auto highest = [&](const SynthClip& c, int joint) {
    double h = 0;
    for (int t = 0; t < frames; ++t) h = std::max<double>(h, c.motion.at(t, joint)[1]);
    return h;
  };
  const SynthClip kick = run(SynthAction::kick, Side::right);
  EXPECT_GT(highest(kick, 8), highest(kick, 7) + 0.2);
  const SynthClip hop = run(SynthAction::hop, Side::left);
  EXPECT_GT(highest(hop, 8), 0.25);
  EXPECT_LT(highest(hop, 7), highest(hop, 8) - 0.1);
}

TEST(SynthAnimator, EveryActionAndLabelAppearsInAFewHundredClips) {
  std::set<SynthAction> kinds;
  std::set<std::string> labels;
  for (int i = 0; i < 300; ++i)
    for (const auto& a : synthesize_clip(5, i).actions) {
      kinds.insert(a.kind);
      for (const auto& l : action_labels(a)) labels.insert(l);
    }
  EXPECT_EQ(static_cast<int>(kinds.size()), kSynthActionCount);
  for (const auto& name : synth_label_names()) EXPECT_TRUE(labels.count(name)) << name;
  EXPECT_EQ(labels.size(), synth_label_names().size());
}

TEST(SynthAnimator, BadFrameRangeIsAnError) {
  EXPECT_THROW(synthesize_clip(0, 0, SynthOptions{100, 50}), Error);
}

}  // namespace
}  // namespace coamd::data
