// Masked mean pooling over time of the recognizer's [32, 196, 512] features, forward and
// backward, against the STREAM ceiling. Every sample is full length, so every frame is read
// (forward) or written (backward) and the byte count is exact: [B, T, C], [B, C] and lengths once.
#include "bench_util.h"
#include "ops/pooling.h"

namespace coamd::bench {
namespace {

void pooling(benchmark::State& state, int64_t batch, int64_t frames, int64_t channels,
             bool backward) {
  const Tensor frames_t = filled({batch, frames, channels}, "frames", 0.25f);
  const Tensor pooled = filled({batch, channels}, "pooled", 0.0f);
  const Tensor lengths = make_tensor(ctx(), {batch}, "lengths", DType::i32);
  upload(ctx(), lengths, std::vector<int32_t>(batch, static_cast<int32_t>(frames)));
  const double bytes = 4.0 * (batch * frames * channels + batch * channels + batch);
  if (!backward)
    run_device(
        state, [&] { ops::masked_mean_forward(ctx(), pooled, frames_t, lengths); }, 0, bytes);
  else
    run_device(
        state, [&] { ops::masked_mean_backward(ctx(), frames_t, pooled, lengths); }, 0, bytes);
}

const Registrar registrar([] {
  for (bool backward : {false, true})
    add(backward ? "masked_mean_backward" : "masked_mean_forward", "32x196x512", "coamd",
        [backward](benchmark::State& state) { pooling(state, 32, 196, 512, backward); });
});

}  // namespace
}  // namespace coamd::bench
