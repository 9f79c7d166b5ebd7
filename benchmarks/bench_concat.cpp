// Concatenation of three [6272, 512] parts along the features and its backward (the split),
// against the STREAM ceiling (bytes: every part and the [6272, 1536] whole moved once).
#include "bench_util.h"
#include "ops/concat.h"

namespace coamd::bench {
namespace {

void concat(benchmark::State& state, int64_t rows, int64_t cols, int parts_count, bool backward) {
  std::vector<Tensor> parts;
  for (int i = 0; i < parts_count; ++i)
    parts.push_back(filled({rows, cols}, "part" + std::to_string(i), 0.25f));
  const Tensor whole = filled({rows, cols * parts_count}, "whole", 0.0f);
  const double bytes = 2 * 4.0 * rows * cols * parts_count;
  if (!backward)
    run_device(state, [&] { ops::concat_forward(ctx(), whole, parts); }, 0, bytes);
  else
    run_device(state, [&] { ops::concat_backward(ctx(), parts, whole); }, 0, bytes);
}

const Registrar registrar([] {
  for (bool backward : {false, true})
    add(backward ? "concat_backward" : "concat_forward", "3x6272x512", "coamd",
        [backward](benchmark::State& state) { concat(state, 6272, 512, 3, backward); });
});

}  // namespace
}  // namespace coamd::bench
