// generate/cleanup.h on procedural motion made to look like a network's: bones that stretch
// smoothly frame by frame, and a body that drifts so its planted feet slide.
#include "generate/cleanup.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "data/animator.h"
#include "data/skeleton.h"
#include "eval/kinematics.h"
#include "expect_error.h"
#include "op_test.h"

namespace coamd::test {
namespace {

using data::Motion;
constexpr double kFps = 20.0;

double distance(const float* a, const float* b) {
  return std::sqrt(std::pow(double(a[0]) - b[0], 2) + std::pow(double(a[1]) - b[1], 2) + std::pow(double(a[2]) - b[2], 2));
}

Motion walk(uint64_t seed, int frames = 100) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  data::ActionInstance a{data::SynthAction::walk_forward, data::Side::left, 0.0, frames / kFps, {}};
  for (double& v : a.vary) v = u(rng);
  return data::animate_actions({a}, frames, seed).motion;
}

// Every bone scaled by 1 + amplitude sin(2 pi t / period_j + phase_j), its direction kept, and
// the whole body moved by `drift` m/s along x, so that a planted foot slides at that speed.
Motion network_like(const Motion& clean, uint64_t seed, double amplitude, double drift) {
  const auto& parents = data::smpl22().parents;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> period(20, 60), phase(0, 6.283185307179586);
  std::vector<double> periods(clean.joints), phases(clean.joints);
  for (int j = 0; j < clean.joints; ++j) {
    periods[j] = period(rng);
    phases[j] = phase(rng);
  }
  Motion m = clean;
  for (int t = 0; t < m.frames; ++t) {
    for (int j = 1; j < m.joints; ++j) {  // parents before children
      const double scale = 1 + amplitude * std::sin(6.283185307179586 * t / periods[j] + phases[j]);
      for (int c = 0; c < 3; ++c)
        m.at(t, j)[c] = static_cast<float>(m.at(t, parents[j])[c] +
                                           scale * (double(clean.at(t, j)[c]) - clean.at(t, parents[j])[c]));
    }
    for (int j = 0; j < m.joints; ++j) m.at(t, j)[0] += static_cast<float>(drift * t / kFps);
  }
  return m;
}

double max_bone_error(const Motion& m, const std::vector<double>& lengths, const std::vector<uint8_t>& frozen = {}) {
  const auto& parents = data::smpl22().parents;
  double worst = 0;
  for (int t = 0; t < m.frames; ++t)
    if (frozen.empty() || !frozen[t])
      for (int j = 1; j < m.joints; ++j)
        worst = std::max(worst, std::abs(distance(m.at(t, j), m.at(t, parents[j])) - lengths[j]));
  return worst;
}

double skating_share(const Motion& m) {
  return eval::share_above(eval::clip_kinematics(m, kFps).skate_speeds, eval::kSkateSpeed);
}

TEST(CleanMotion, BonesTakeTheirLengthsExactlyAndTheTrunkKeepsItsDirections) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const Motion raw = network_like(walk(seed), seed, 0.12, 0.0);
  const std::vector<double> lengths = generate::median_bone_lengths(raw);
  ASSERT_GT(max_bone_error(raw, lengths), 0.02) << "the perturbation must stretch bones for the test to mean anything";

  Motion m = raw;
  const generate::CleanupReport report = generate::clean_motion(m, kFps);
  EXPECT_LT(max_bone_error(m, lengths), 1e-5);
  EXPECT_NEAR(report.bone_change, max_bone_error(raw, lengths), 1e-6);
  const auto& parents = data::smpl22().parents;
  for (int t = 0; t < m.frames; ++t) {
    for (int c = 0; c < 3; ++c) ASSERT_EQ(m.at(t, 0)[c], raw.at(t, 0)[c]) << "the pelvis moved at frame " << t;
    for (int j : {3, 6, 9, 12, 13, 14, 15}) {  // spine, neck, collars, head: along the network's bone
      double dot = 0, a = 0, b = 0;
      for (int c = 0; c < 3; ++c) {
        const double x = double(raw.at(t, j)[c]) - raw.at(t, parents[j])[c];
        const double y = double(m.at(t, j)[c]) - m.at(t, parents[j])[c];
        dot += x * y;
        a += x * x;
        b += y * y;
      }
      ASSERT_GT(dot / std::sqrt(a * b), 1 - 1e-6) << "joint " << j << " frame " << t;
    }
  }
  // Given lengths are the lengths taken.
  std::vector<double> given = lengths;
  for (double& l : given) l *= 1.05;
  Motion g = raw;
  generate::clean_motion(g, kFps, {}, given);
  EXPECT_LT(max_bone_error(g, given), 1e-5);
}

TEST(CleanMotion, FeetStayWhereTheNetworkPutThemAndNothingJumps) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const Motion raw = network_like(walk(seed), seed, 0.08, 0.0);
  Motion m = raw;
  generate::clean_motion(m, kFps);
  const eval::ClipKinematics before = eval::clip_kinematics(raw, kFps), after = eval::clip_kinematics(m, kFps);
  EXPECT_LE(after.spike_frames, before.spike_frames);
  EXPECT_LE(after.penetrating_frames, before.penetrating_frames);
  // Soft reach leaves an ankle short of the network's by a few centimetres at most, where its leg
  // is nearly straight or longer than the median bones; the planted ankles may also move sideways
  // (the network's bones moved the toes), so they are judged by height.
  for (int j : {7, 8}) {
    std::vector<double> misses;
    for (int t = 0; t < m.frames; ++t) misses.push_back(std::abs(double(m.at(t, j)[1]) - raw.at(t, j)[1]));
    EXPECT_LT(eval::percentile(misses, 50), 0.01) << "joint " << j;
    EXPECT_LT(eval::percentile(misses, 100), 0.08) << "joint " << j;
  }
  // No joint moves much faster from frame to frame than the network's did.
  for (int j = 0; j < m.joints; ++j)
    EXPECT_LT(eval::percentile(after.speed[j], 100), eval::percentile(before.speed[j], 100) + 0.5) << "joint " << j;
}

TEST(CleanMotion, PlantedFeetStopSliding) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const Motion clean = walk(seed);
  const Motion raw = network_like(clean, seed, 0.0, 0.35);  // feet slide at 0.35 m/s while planted
  Motion m = raw;
  const generate::CleanupReport report = generate::clean_motion(m, kFps);
  std::printf("skating share: procedural %.3f, drifted %.3f, cleaned %.3f; %d planted foot-frames, shift %.3f m, "
              "%d out of reach\n",
              skating_share(clean), skating_share(raw), skating_share(m), report.locked_frames, report.foot_shift,
              report.out_of_reach);
  EXPECT_GT(skating_share(raw), 0.5) << "the drift must make the feet slide for the test to mean anything";
  EXPECT_LT(skating_share(m), 0.5 * skating_share(raw));
  EXPECT_GT(report.locked_frames, 0);
  EXPECT_LE(report.foot_shift, generate::kMaxFootShift + 1e-9);
  EXPECT_LE(eval::clip_kinematics(m, kFps).spike_frames, eval::clip_kinematics(raw, kFps).spike_frames);
}

TEST(CleanMotion, FrozenFramesAreNotWrittenAndTheFramesBesideThemBlendIn) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const Motion kept = walk(seed);
  Motion raw = network_like(kept, seed, 0.1, 0.3);
  // Frames [a, b) are the edit; the others are the input's own.
  std::mt19937_64 rng(seed);
  const int a = std::uniform_int_distribution<int>(5, 40)(rng), b = std::uniform_int_distribution<int>(a + 20, 95)(rng);
  std::vector<uint8_t> frozen(raw.frames, 1), blending(raw.frames, 0);
  for (int t = a; t < b; ++t) {
    frozen[t] = 0;
    blending[t] = t - a < generate::kBlendFrames || b - 1 - t < generate::kBlendFrames;
  }
  for (int t = 0; t < raw.frames; ++t)
    if (frozen[t]) std::copy_n(kept.at(t, 0), 3 * kept.joints, raw.at(t, 0));
  Motion m = raw;
  const std::vector<double> lengths = generate::median_bone_lengths(raw, frozen);
  generate::clean_motion(m, kFps, frozen, lengths);
  const size_t frame = 3 * size_t(m.joints);
  for (int t = 0; t < m.frames; ++t)
    if (frozen[t])
      for (size_t i = 0; i < frame; ++i) ASSERT_EQ(m.xyz[t * frame + i], raw.xyz[t * frame + i]) << "frame " << t;
  // Away from the seams every bone has the kept frames' length (the procedural body's, constant).
  std::vector<uint8_t> not_fitted = frozen;
  for (int t = 0; t < m.frames; ++t) not_fitted[t] |= blending[t];
  EXPECT_LT(max_bone_error(m, lengths, not_fitted), 1e-5);
  EXPECT_LT(max_bone_error(m, generate::median_bone_lengths(kept), not_fitted), 1e-4);
  // Beside the seams the pose blends from the network's: the frame next to a kept one moves a
  // (kBlendFrames + 1)-th of its own clean-up, which is not much more than the others' (measured:
  // at most 0.28 of the largest over 360 seeds; without the blend, 0.34 and more over 30 seeds).
  auto moved = [&](int t) {
    double worst = 0;
    for (int j = 0; j < m.joints; ++j) worst = std::max(worst, distance(m.at(t, j), raw.at(t, j)));
    return worst;
  };
  double most = 0;
  for (int t = a; t < b; ++t) most = std::max(most, moved(t));
  for (int t : {a, b - 1}) {
    EXPECT_LE(moved(t), 2.0 * most / (generate::kBlendFrames + 1)) << "frame " << t;
  }
}

TEST(CleanMotion, RefusesWhatItCannotClean) {
  Motion m = walk(1, 20);
  Motion few = m;
  few.joints = 21;
  few.xyz.resize(size_t(few.frames) * 21 * 3);
  expect_error([&] { generate::clean_motion(few, kFps); }, Status::invalid_argument, {"clean_motion", "21"});
  expect_error([&] { generate::clean_motion(m, kFps, std::vector<uint8_t>(19, 0)); }, Status::invalid_argument,
               {"frozen", "19", "20"});
  expect_error([&] { generate::clean_motion(m, kFps, {}, std::vector<double>(21, 0.1)); }, Status::invalid_argument,
               {"21 bone lengths"});
  expect_error([&] { generate::clean_motion(m, kFps, {}, std::vector<double>(22, -0.1)); }, Status::invalid_argument,
               {"non-negative"});
  Motion nan = m;
  nan.at(7, 4)[1] = std::numeric_limits<float>::quiet_NaN();
  expect_error([&] { generate::clean_motion(nan, kFps); }, Status::numeric_error, {"clean_motion"});
}

}  // namespace
}  // namespace coamd::test
