// Bone and motion streams of 64 motions x 196 frames x 22 joints (66 channels), forward and
// backward, against the STREAM ceiling. Every motion is full length so every frame is computed;
// bytes: x, bone and motion moved once (forward); d_bone, d_motion read and d_x read and written
// (the backward accumulates).
#include "bench_util.h"
#include "ops/streams.h"

namespace coamd::bench {
namespace {

void streams(benchmark::State& state, int64_t batch, int64_t frames, int64_t joints,
             bool backward) {
  const Shape shape{batch, frames, joints * 3};
  const Tensor x = filled(shape, "x", 0.25f), bone = filled(shape, "bone", 0.0f);
  const Tensor motion = filled(shape, "motion", 0.0f);
  const Tensor lengths = make_tensor(ctx(), {batch}, "lengths", DType::i32);
  upload(ctx(), lengths, std::vector<int32_t>(batch, static_cast<int32_t>(frames)));
  // A chain skeleton: each joint's parent is the previous one, the root its own.
  std::vector<int32_t> refs(joints);
  for (int64_t j = 1; j < joints; ++j) refs[j] = static_cast<int32_t>(j - 1);
  const Tensor bone_ref = make_tensor(ctx(), {joints}, "bone_ref", DType::i32);
  upload(ctx(), bone_ref, refs);
  const double n = 4.0 * batch * frames * joints * 3;
  if (!backward)
    run_device(
        state, [&] { ops::streams_forward(ctx(), bone, motion, x, lengths, bone_ref); }, 0, 3 * n);
  else  // d_x = x, d_bone = bone, d_motion = motion
    run_device(
        state, [&] { ops::streams_backward(ctx(), x, bone, motion, lengths, bone_ref); }, 0,
        4 * n);
}

const Registrar registrar([] {
  for (bool backward : {false, true})
    add(backward ? "streams_backward" : "streams_forward", "64x196x66", "coamd",
        [backward](benchmark::State& state) { streams(state, 64, 196, 22, backward); });
});

}  // namespace
}  // namespace coamd::bench
