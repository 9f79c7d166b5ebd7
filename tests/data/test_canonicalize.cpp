// Canonical frame and mirroring, checked on the real HumanML3D sample (already canonical) and on
// arbitrarily moved copies of it.
#include <cmath>
#include <random>

#include "data/canonicalize.h"
#include "data/npy.h"
#include "data_test.h"

namespace coamd::test {
namespace {

data::Motion load_sample() {
  const auto a = data::read_npy(shared_file("data/humanml3d_sample/new_joints/000000.npy"));
  return {static_cast<int>(a.shape[0]), static_cast<int>(a.shape[1]), a.data};
}

float max_abs_diff(const data::Motion& a, const data::Motion& b) {
  float worst = 0.0f;
  for (size_t i = 0; i < a.xyz.size(); ++i) worst = std::max(worst, std::abs(a.xyz[i] - b.xyz[i]));
  return worst;
}

TEST(Canonicalize, TheHumanML3DSampleIsAlreadyCanonical) {
  COAMD_REQUIRE_SHARED(path, "data/humanml3d_sample/new_joints/000000.npy");
  const auto sample = load_sample();
  const auto f = data::facing_xz(sample, 0, data::smpl22());
  EXPECT_NEAR(f[0], 0.0, 1e-3);
  EXPECT_NEAR(f[1], 1.0, 1e-3);
  EXPECT_GT(sample.at(0, 1)[0], 0.0f) << "the subject's left hip is at +X";
  auto copy = sample;
  data::canonicalize(copy, data::smpl22());
  const float diff = max_abs_diff(copy, sample);
  std::cout << "[ measure  ] canonicalising the HumanML3D sample moves it by at most " << diff * 1000
            << " mm\n";
  EXPECT_LT(diff, 1e-3f);
}

TEST(Canonicalize, UndoesAnyYawAndTranslation) {
  COAMD_REQUIRE_SHARED(path, "data/humanml3d_sample/new_joints/000000.npy");
  const auto sample = load_sample();
  const uint64_t seed = std::random_device{}();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI), shift(-5.0, 5.0);
  for (int trial = 0; trial < 4; ++trial) {
    const double a = angle(rng), dx = shift(rng), dy = shift(rng), dz = shift(rng);
    auto moved = sample;
    for (size_t i = 0; i < moved.xyz.size(); i += 3) {
      const double x = moved.xyz[i], z = moved.xyz[i + 2];
      moved.xyz[i] = static_cast<float>(std::cos(a) * x + std::sin(a) * z + dx);
      moved.xyz[i + 1] = static_cast<float>(moved.xyz[i + 1] + dy);
      moved.xyz[i + 2] = static_cast<float>(-std::sin(a) * x + std::cos(a) * z + dz);
    }
    data::canonicalize(moved, data::smpl22());
    EXPECT_LT(max_abs_diff(moved, sample), 1e-4f) << "yaw " << a;
  }
}

TEST(Canonicalize, FloorPutsTheLowestJointAtZero) {
  data::Motion m{2, 22, std::vector<float>(132, 1.0f)};
  m.at(1, 7)[1] = -0.25f;
  m.at(0, 3)[1] = 2.0f;
  data::put_on_floor(m);
  EXPECT_EQ(m.at(1, 7)[1], 0.0f);
  EXPECT_EQ(m.at(0, 3)[1], 2.25f);
  EXPECT_EQ(m.at(0, 3)[0], 1.0f) << "x untouched";
}

TEST(Canonicalize, RejectsDegenerateAndMismatchedMotions) {
  data::Motion flat{3, 22, std::vector<float>(198, 0.0f)};
  expect_error([&] { data::canonicalize(flat, data::smpl22()); }, Status::numeric_error, {"frame 0"});
  expect_error([&] { data::canonicalize(flat, data::kit21()); }, Status::invalid_argument, {"kit21"});
  data::Motion empty{0, 22, {}};
  expect_error([&] { data::mirror(empty, data::smpl22()); }, Status::invalid_argument, {"no frames"});
}

TEST(Mirror, SwapsSidesNegatesXAndKeepsTheFacing) {
  COAMD_REQUIRE_SHARED(path, "data/humanml3d_sample/new_joints/000000.npy");
  const auto sample = load_sample();
  auto m = sample;
  data::mirror(m, data::smpl22());
  for (int t = 0; t < m.frames; t += 17) {
    EXPECT_EQ(m.at(t, 1)[0], -sample.at(t, 2)[0]);  // new left hip = mirrored right hip
    EXPECT_EQ(m.at(t, 20)[1], sample.at(t, 21)[1]);
    EXPECT_EQ(m.at(t, 15)[2], sample.at(t, 15)[2]);
  }
  const auto f = data::facing_xz(m, 0, data::smpl22());
  EXPECT_NEAR(f[1], 1.0, 1e-3) << "a mirrored canonical clip still faces +Z";
  data::mirror(m, data::smpl22());
  EXPECT_EQ(m.xyz, sample.xyz);
}

TEST(Mirror, SwapsSideWordsInCaptions) {
  EXPECT_EQ(data::mirror_caption("a man kicks with his left leg, then turns right."),
            "a man kicks with his right leg, then turns left.");
  EXPECT_EQ(data::mirror_caption("Left hand circles clockwise"), "Right hand circles counterclockwise");
  EXPECT_EQ(data::mirror_caption("spins counter-clockwise and anticlockwise"), "spins clockwise and clockwise");
  EXPECT_EQ(data::mirror_caption("walks leftwards, LEFT-right"), "walks rightwards, RIGHT-left");
  EXPECT_EQ(data::mirror_caption("his/DET left/ADJ leg/NOUN"), "his/DET right/ADJ leg/NOUN");
  EXPECT_EQ(data::mirror_caption("bright leftover cleft"), "bright leftover cleft") << "whole words only";
  EXPECT_EQ(data::mirror_caption(""), "");
}

}  // namespace
}  // namespace coamd::test
