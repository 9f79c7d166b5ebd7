// LayerNorm over the transformer's activations (6272 tokens x width 1024), forward and backward,
// against the STREAM ceiling (bytes: every [rows, C] tensor read or written once).
#include "bench_util.h"
#include "ops/layernorm.h"

namespace coamd::bench {
namespace {

void layernorm(benchmark::State& state, int64_t rows, int64_t cols, bool backward) {
  const Tensor in = filled({rows, cols}, "in", 0.25f), out = filled({rows, cols}, "out", 0.0f);
  const Tensor mean = filled({rows}, "mean", 0.0f), rstd = filled({rows}, "rstd", 1.0f);
  const Tensor w = filled({cols}, "weight", 1.0f), b = filled({cols}, "bias", 0.0f);
  const Tensor dw = filled({cols}, "d_weight", 0.0f), db = filled({cols}, "d_bias", 0.0f);
  const double n = 4.0 * rows * cols;
  if (!backward)
    run_device(
        state, [&] { ops::layernorm_forward(ctx(), out, mean, rstd, in, w, b, 1e-5f); }, 0, 2 * n);
  else  // d_in = out, d_out = in: reads d_out and in, writes d_in
    run_device(
        state, [&] { ops::layernorm_backward(ctx(), out, dw, db, in, in, mean, rstd, w); }, 0,
        3 * n);
}

const Registrar registrar([] {
  for (bool backward : {false, true})
    add(backward ? "layernorm_backward" : "layernorm_forward", "6272x1024", "coamd",
        [backward](benchmark::State& state) { layernorm(state, 6272, 1024, backward); });
});

}  // namespace
}  // namespace coamd::bench
