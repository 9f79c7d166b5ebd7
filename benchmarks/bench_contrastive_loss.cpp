// The evaluator's margin contrastive loss on a training batch (32 pairs of 512-d embeddings, the
// T2M evaluator's), forward and backward, against the STREAM ceiling (bytes: text and motion, and
// the backward's two gradients, moved once each; the row re-reads of the shifted pairs are not
// counted).
#include "bench_util.h"
#include "ops/contrastive_loss.h"

namespace coamd::bench {
namespace {

void contrastive_loss(benchmark::State& state, int64_t batch, int64_t width, bool backward) {
  const Tensor text = filled({batch, width}, "text", 0.25f), motion = filled({batch, width}, "motion", 0.5f);
  const Tensor d_text = filled({batch, width}, "d_text", 0.0f), d_motion = filled({batch, width}, "d_motion", 0.0f);
  const Tensor matched = filled({1}, "matched", 0.0f), mismatched = filled({1}, "mismatched", 0.0f);
  const double matrix = 4.0 * batch * width;
  if (!backward)
    run_device(
        state, [&] { ops::contrastive_loss_forward(ctx(), matched, mismatched, text, motion, 1, 10.0f); }, 0,
        2 * matrix);
  else
    run_device(
        state, [&] { ops::contrastive_loss_backward(ctx(), d_text, d_motion, text, motion, 1, 10.0f, 1.0f); }, 0,
        4 * matrix);
}

const Registrar registrar([] {
  for (bool backward : {false, true})
    add(backward ? "contrastive_loss_backward" : "contrastive_loss_forward", "32x512", "coamd",
        [backward](benchmark::State& state) { contrastive_loss(state, 32, 512, backward); });
});

}  // namespace
}  // namespace coamd::bench
