#include "ops/streams.h"

#include <random>

#include "data/skeleton.h"
#include "op_test.h"
#include "ref/streams.h"

namespace coamd::test {
namespace {

// Lengths covering empty, full and partial sequences.
std::vector<int> random_lengths(int batch, int frames, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<int> lengths(batch);
  for (int b = 0; b < batch; ++b)
    lengths[b] = b == 0 ? frames : b == 1 ? 0 : std::uniform_int_distribution<int>(0, frames)(rng);
  return lengths;
}

struct Case {
  int batch, frames;
  const data::Skeleton* skeleton;
};

std::vector<Case> cases() {
  std::vector<Case> out;
  for (int frames : kEdgeSizes) out.push_back({3, frames, &data::smpl22()});
  out.push_back({4, 20, &data::kit21()});
  return out;
}

Tensor upload_i32(const std::vector<int>& values, const std::string& name) {
  Tensor t = make_tensor(ctx(), {static_cast<int64_t>(values.size())}, name, DType::i32);
  upload(ctx(), t, std::vector<int32_t>(values.begin(), values.end()));
  return t;
}

TEST(Streams, ForwardMatchesReference) {
  for (const Case& c : cases()) {
    const uint64_t seed = fresh_seed();
    const int width = c.skeleton->dims();
    SCOPED_TRACE(c.skeleton->name + " frames=" + std::to_string(c.frames) + " seed=" + std::to_string(seed));
    const std::vector<int> lengths = random_lengths(c.batch, c.frames, seed);
    const ref::Vec x = random_vec(int64_t(c.batch) * c.frames * width, seed + 1);
    Guarded gx({c.batch, c.frames, width}, "x"), bone({c.batch, c.frames, width}, "bone"),
        motion({c.batch, c.frames, width}, "motion");
    gx.set(x);
    ops::streams_forward(ctx(), bone, motion, gx, upload_i32(lengths, "lengths"),
                         upload_i32(c.skeleton->bone_ref, "bone_ref"));
    const ref::StreamsRef want = ref::streams_forward(x, lengths, c.skeleton->bone_ref, c.batch, c.frames);
    expect_nmse(bone.get(), want.bone, 1e-14, "bone");
    expect_nmse(motion.get(), want.motion, 1e-14, "motion");

  }
}

TEST(Streams, BackwardAccumulatesTheReferenceGradient) {
  for (const Case& c : cases()) {
    for (int which = 0; which < 3; ++which) {  // both streams, bone only, motion only
      const uint64_t seed = fresh_seed();
      const int width = c.skeleton->dims();
      SCOPED_TRACE(c.skeleton->name + " frames=" + std::to_string(c.frames) + " which=" +
                   std::to_string(which) + " seed=" + std::to_string(seed));
      const Shape shape{c.batch, c.frames, width};
      const int64_t n = shape_numel(shape);
      const std::vector<int> lengths = random_lengths(c.batch, c.frames, seed);
      const ref::Vec prior = random_vec(n, seed + 1);
      const ref::Vec g_bone = which == 2 ? ref::Vec::Zero(n) : random_vec(n, seed + 2);
      const ref::Vec g_motion = which == 1 ? ref::Vec::Zero(n) : random_vec(n, seed + 3);
      Guarded d_x(shape, "d_x"), d_bone(shape, "d_bone"), d_motion(shape, "d_motion");
      d_x.set(prior);
      d_bone.set(g_bone);
      d_motion.set(g_motion);
      ops::streams_backward(ctx(), d_x, which == 2 ? Tensor{} : d_bone.tensor(),
                            which == 1 ? Tensor{} : d_motion.tensor(), upload_i32(lengths, "lengths"),
                            upload_i32(c.skeleton->bone_ref, "bone_ref"));
      const ref::Vec want =
          prior + ref::streams_backward(g_bone, g_motion, lengths, c.skeleton->bone_ref, c.batch, c.frames);
      expect_nmse(d_x.get(), want, 1e-13, "d_x");
    }
  }
}

TEST(Streams, ReferenceBackwardMatchesFiniteDifferences) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const auto& sk = data::smpl22();
  const int batch = 2, frames = 5;
  const std::vector<int> lengths = {5, 3};
  const int64_t n = int64_t(batch) * frames * sk.dims();
  const ref::Vec x = random_vec(n, seed), gb = random_vec(n, seed + 1), gm = random_vec(n, seed + 2);
  auto f = [&](const ref::Vec& v) {
    const ref::StreamsRef s = ref::streams_forward(v, lengths, sk.bone_ref, batch, frames);
    return s.bone.dot(gb) + s.motion.dot(gm);
  };
  expect_gradient(f, x, ref::streams_backward(gb, gm, lengths, sk.bone_ref, batch, frames), 1e-7,
                  "streams");
}

TEST(Streams, ShapeErrorsNameTheTensor) {
  Guarded x({2, 4, 66}, "x"), bone({2, 4, 66}, "bone"), motion({2, 4, 65}, "motion");
  const Tensor lengths = upload_i32({4, 4}, "lengths");
  const Tensor bad_lengths = upload_i32({4, 4, 4}, "bad_lengths");
  const Tensor refs = upload_i32(data::smpl22().bone_ref, "bone_ref");
  auto expect_error = [](const std::function<void()>& f, const std::string& needle) {
    try {
      f();
      ADD_FAILURE() << "expected an error naming " << needle;
    } catch (const Error& e) {
      EXPECT_EQ(e.status(), Status::invalid_argument);
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error([&] { ops::streams_forward(ctx(), bone, motion, x, lengths, refs); }, "'motion'");
  expect_error([&] { ops::streams_forward(ctx(), bone, bone, x, bad_lengths, refs); }, "'bad_lengths'");
  expect_error([&] { ops::streams_backward(ctx(), x, bone, motion, lengths, refs); }, "'motion'");
}

}  // namespace
}  // namespace coamd::test
