// Elementwise activations at the model's activation sizes, against the STREAM ceiling: one read
// and one write per element, so GB/s is directly comparable to ceiling/stream_triad.
#include "bench_util.h"
#include "ops/activation.h"

namespace coamd::bench {
namespace {

void activation(benchmark::State& state, ops::Activation a, int64_t rows, int64_t cols) {
  const Tensor in = filled({rows, cols}, "in", 0.25f), out = filled({rows, cols}, "out", 0.0f);
  run_device(
      state, [&] { ops::activation_forward(ctx(), a, out, in); }, 0, 2.0 * 4.0 * rows * cols);
}

const Registrar registrar([] {
  for (auto a : {ops::Activation::gelu, ops::Activation::silu})
    for (int64_t cols : {1024, 4096})
      add(std::string(ops::activation_name(a)) + "_forward", "6272x" + std::to_string(cols),
          "coamd", [a, cols](benchmark::State& state) { activation(state, a, 6272, cols); });
});

}  // namespace
}  // namespace coamd::bench
