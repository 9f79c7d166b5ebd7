// Masked regression losses of the autoencoder's reconstruction (64 x 196 frames x 66), forward
// and backward, against the STREAM ceiling (bytes: pred, target and the row mask read once, the
// backward's d_pred written once; the forward's one-element loss is not counted).
#include "bench_util.h"
#include "ops/loss.h"

namespace coamd::bench {
namespace {

void loss(benchmark::State& state, ops::Regression kind, int64_t rows, int64_t cols,
          bool backward) {
  const Tensor pred = filled({rows, cols}, "pred", 0.25f);
  const Tensor target = filled({rows, cols}, "target", 0.5f);
  const Tensor d_pred = filled({rows, cols}, "d_pred", 0.0f);
  const Tensor mask = filled({rows}, "mask", 1.0f), out = filled({1}, "loss", 0.0f);
  const double n = 4.0 * rows * cols, r = 4.0 * rows;
  if (!backward)
    run_device(
        state, [&] { ops::regression_loss_forward(ctx(), kind, out, pred, target, mask, 1.0f); },
        0, 2 * n + r);
  else
    run_device(
        state,
        [&] { ops::regression_loss_backward(ctx(), kind, d_pred, pred, target, mask, 1.0f, 1.0f); },
        0, 3 * n + r);
}

const Registrar registrar([] {
  for (auto kind : {ops::Regression::l1, ops::Regression::smooth_l1, ops::Regression::mse})
    for (bool backward : {false, true})
      add(std::string(ops::regression_name(kind)) + (backward ? "_loss_backward" : "_loss_forward"),
          "12544x66", "coamd",
          [kind, backward](benchmark::State& state) { loss(state, kind, 64 * 196, 66, backward); });
});

}  // namespace
}  // namespace coamd::bench
