// The three streams (host reference): definitions, padding, and the motion inverse.
#include <random>

#include "data/streams.h"
#include "data_test.h"

namespace coamd::test {
namespace {

struct Batch {
  data::SequenceShape shape;
  std::vector<int> lengths;
  std::vector<float> x;
};

Batch random_batch(uint64_t seed, const data::SequenceShape& shape) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> value(-1.0f, 1.0f);
  Batch b{shape, {}, std::vector<float>(shape.size(), 0.0f)};
  const size_t row = static_cast<size_t>(shape.joints) * 3;
  for (int i = 0; i < shape.batch; ++i) {
    b.lengths.push_back(static_cast<int>(rng() % (shape.frames + 1)));
    for (int t = 0; t < b.lengths.back(); ++t)
      for (size_t k = 0; k < row; ++k) b.x[(static_cast<size_t>(i) * shape.frames + t) * row + k] = value(rng);
  }
  b.lengths[0] = shape.frames;  // one full sequence
  return b;
}

TEST(Streams, MatchTheirDefinitionsAndAreZeroInPadding) {
  const uint64_t seed = std::random_device{}();
  SCOPED_TRACE("seed " + std::to_string(seed));
  for (const auto* skeleton : {&data::smpl22(), &data::kit21()}) {
    const data::SequenceShape shape{5, 17, skeleton->num_joints()};
    const Batch b = random_batch(seed, shape);
    const auto s = data::make_streams(b.x, b.lengths, shape, *skeleton);
    const int J = shape.joints;
    auto at = [&](const std::vector<float>& v, int i, int t, int j, int c) {
      return v[((static_cast<size_t>(i) * shape.frames + t) * J + j) * 3 + c];
    };
    for (int i = 0; i < shape.batch; ++i)
      for (int t = 0; t < shape.frames; ++t)
        for (int j = 0; j < J; ++j)
          for (int c = 0; c < 3; ++c) {
            const bool valid = t < b.lengths[i];
            const float x = at(b.x, i, t, j, c);
            EXPECT_EQ(at(s.joint, i, t, j, c), valid ? x : 0.0f);
            EXPECT_EQ(at(s.bone, i, t, j, c), valid ? x - at(b.x, i, t, skeleton->bone_ref[j], c) : 0.0f);
            EXPECT_EQ(at(s.motion, i, t, j, c), valid && t > 0 ? x - at(b.x, i, t - 1, j, c) : 0.0f);
          }
    // spine3's bone is zero for smpl22.
    if (skeleton == &data::smpl22()) {
      EXPECT_EQ(at(s.bone, 0, 3, 9, 1), 0.0f);
    }
  }
}

TEST(Streams, MotionCumulativeSumRecoversTheJoints) {
  const uint64_t seed = std::random_device{}();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const data::SequenceShape shape{4, 196, 22};
  const Batch b = random_batch(seed, shape);
  const auto s = data::make_streams(b.x, b.lengths, shape, data::smpl22());
  std::vector<float> first(static_cast<size_t>(shape.batch) * 66);
  for (int i = 0; i < shape.batch; ++i)
    std::copy_n(b.x.begin() + static_cast<size_t>(i) * shape.frames * 66, 66, first.begin() + i * 66);
  const auto x = data::joints_from_motion(s.motion, first, b.lengths, shape);
  ASSERT_EQ(x.size(), b.x.size());
  for (size_t i = 0; i < x.size(); ++i) ASSERT_NEAR(x[i], b.x[i], 1e-5f) << i;
}

TEST(Streams, RejectMismatchedShapes) {
  const data::SequenceShape shape{2, 4, 22};
  const std::vector<float> x(shape.size());
  expect_error([&] { data::make_streams(x, {4}, shape, data::smpl22()); }, Status::invalid_argument,
               {"make_streams", "lengths"});
  expect_error([&] { data::make_streams(x, {4, 5}, shape, data::smpl22()); }, Status::invalid_argument,
               {"length 5"});
  expect_error([&] { data::make_streams(std::vector<float>(3), {4, 4}, shape, data::smpl22()); },
               Status::invalid_argument, {"holds 3 values"});
  expect_error([&] { data::make_streams(x, {4, 4}, shape, data::kit21()); }, Status::invalid_argument,
               {"bone_ref"});
  expect_error([&] { data::joints_from_motion(x, std::vector<float>(5), {4, 4}, shape); },
               Status::invalid_argument, {"first"});
}

}  // namespace
}  // namespace coamd::test
