// Nearest-neighbour 2x upsampling in the autoencoder's decoder: [64, 98, 512] -> [64, 196, 512],
// forward and backward, against the STREAM ceiling (bytes: input and output each moved once).
#include "bench_util.h"
#include "ops/upsample.h"

namespace coamd::bench {
namespace {

void upsample(benchmark::State& state, int64_t batch, int64_t frames, int64_t channels,
              bool backward) {
  const Tensor in = filled({batch, frames, channels}, "in", 0.25f);
  const Tensor out = filled({batch, 2 * frames, channels}, "out", 0.0f);
  const double bytes = 3 * 4.0 * batch * frames * channels;
  if (!backward)
    run_device(state, [&] { ops::upsample2x_forward(ctx(), out, in); }, 0, bytes);
  else  // d_in = in, d_out = out
    run_device(state, [&] { ops::upsample2x_backward(ctx(), in, out); }, 0, bytes);
}

const Registrar registrar([] {
  for (bool backward : {false, true})
    add(backward ? "upsample2x_backward" : "upsample2x_forward", "64x98x512", "coamd",
        [backward](benchmark::State& state) { upsample(state, 64, 98, 512, backward); });
});

}  // namespace
}  // namespace coamd::bench
