// Row-wise L2 normalisation of 256 embeddings x 512 (the contrastive batch), forward and
// backward, against the STREAM ceiling (bytes: every [rows, C] and [rows] tensor moved once).
#include "bench_util.h"
#include "ops/l2_normalize.h"

namespace coamd::bench {
namespace {

void l2_normalize(benchmark::State& state, int64_t rows, int64_t cols, bool backward) {
  const Tensor in = filled({rows, cols}, "in", 0.25f), out = filled({rows, cols}, "out", 0.0f);
  const Tensor norm = filled({rows}, "norm", 1.0f);
  const double n = 4.0 * rows * cols, r = 4.0 * rows;
  if (!backward)
    run_device(
        state, [&] { ops::l2_normalize_forward(ctx(), out, norm, in, 1e-8f); }, 0, 2 * n + r);
  else  // d_in = d_out = in (the op allows the alias), out = out
    run_device(
        state, [&] { ops::l2_normalize_backward(ctx(), in, in, out, norm); }, 0, 3 * n + r);
}

const Registrar registrar([] {
  for (bool backward : {false, true})
    add(backward ? "l2_normalize_backward" : "l2_normalize_forward", "256x512", "coamd",
        [backward](benchmark::State& state) { l2_normalize(state, 256, 512, backward); });
});

}  // namespace
}  // namespace coamd::bench
