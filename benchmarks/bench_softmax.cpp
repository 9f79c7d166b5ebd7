// Softmax over rows: wide rows (6272 x 1024) and attention probabilities (32 x 16 heads x 49
// queries over 49 keys), forward and backward, against the STREAM ceiling.
#include "bench_util.h"
#include "ops/softmax.h"

namespace coamd::bench {
namespace {

void softmax(benchmark::State& state, int64_t rows, int cols, bool backward) {
  const Tensor x = filled({rows, cols}, "x", 0.25f), y = filled({rows, cols}, "y", 0.0f);
  const Tensor g = filled({rows, cols}, "g", 0.5f);
  const double n = 4.0 * rows * cols;
  if (!backward)
    run_device(
        state, [&] { ops::softmax_forward(ctx(), y, x, cols); }, 0, 2 * n);
  else  // reads d_out and out, writes d_in
    run_device(
        state, [&] { ops::softmax_backward(ctx(), y, g, x, cols); }, 0, 3 * n);
}

const Registrar registrar([] {
  const std::pair<int64_t, int> shapes[] = {{6272, 1024}, {32 * 16 * 49, 49}};
  for (bool backward : {false, true})
    for (auto [rows, cols] : shapes)
      add(backward ? "softmax_backward" : "softmax_forward",
          std::to_string(rows) + "x" + std::to_string(cols), "coamd",
          [rows = rows, cols = cols, backward](benchmark::State& state) {
            softmax(state, rows, cols, backward);
          });
});

}  // namespace
}  // namespace coamd::bench
