// Symmetric InfoNCE over the 256 x 256 similarity matrix of a contrastive batch, forward and
// backward, without and with a false-negative mask, against the STREAM ceiling (bytes: sim, the
// mask when given and the backward's d_sim moved once each; the one-element loss is not counted).
#include "bench_util.h"
#include "ops/info_nce.h"

namespace coamd::bench {
namespace {

void info_nce(benchmark::State& state, int64_t n, bool masked, bool backward) {
  const Tensor sim = filled({n, n}, "sim", 0.25f), d_sim = filled({n, n}, "d_sim", 0.0f);
  const Tensor exclude = masked ? filled({n, n}, "exclude", 0.0f) : Tensor{};
  const Tensor loss = filled({1}, "loss", 0.0f);
  const double matrix = 4.0 * n * n, tensors = (masked ? 2 : 1) + (backward ? 1 : 0);
  if (!backward)
    run_device(
        state, [&] { ops::info_nce_forward(ctx(), loss, sim, exclude, 0.07f); }, 0,
        tensors * matrix);
  else
    run_device(
        state, [&] { ops::info_nce_backward(ctx(), d_sim, sim, exclude, 0.07f, 1.0f); }, 0,
        tensors * matrix);
}

const Registrar registrar([] {
  for (bool backward : {false, true})
    for (bool masked : {false, true})
      add(backward ? "info_nce_backward" : "info_nce_forward",
          masked ? "256x256_excluded" : "256x256", "coamd",
          [masked, backward](benchmark::State& state) { info_nce(state, 256, masked, backward); });
});

}  // namespace
}  // namespace coamd::bench
