// Elementwise activations at the model's activation sizes, against the STREAM ceiling: forward
// reads in and writes out; backward reads d_out and in and writes d_in (bytes counted per tensor).
#include "bench_util.h"
#include "ops/activation.h"

namespace coamd::bench {
namespace {

void activation(benchmark::State& state, ops::Activation a, bool backward, int64_t rows,
                int64_t cols) {
  const Tensor in = filled({rows, cols}, "in", 0.25f), out = filled({rows, cols}, "out", 0.0f);
  const Tensor d_out = filled({rows, cols}, "d_out", 0.5f);
  const double bytes = 4.0 * rows * cols;
  if (backward)
    run_device(
        state, [&] { ops::activation_backward(ctx(), a, out, d_out, in); }, 0, 3 * bytes);
  else
    run_device(
        state, [&] { ops::activation_forward(ctx(), a, out, in); }, 0, 2 * bytes);
}

const Registrar registrar([] {
  for (auto a : {ops::Activation::gelu, ops::Activation::silu})
    for (bool backward : {false, true})
      for (int64_t cols : {1024, 4096})
        add(std::string(ops::activation_name(a)) + (backward ? "_backward" : "_forward"),
            "6272x" + std::to_string(cols), "coamd", [a, backward, cols](benchmark::State& state) {
              activation(state, a, backward, 6272, cols);
            });
});

}  // namespace
}  // namespace coamd::bench
