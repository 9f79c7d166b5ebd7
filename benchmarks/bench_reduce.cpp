// Deterministic reductions at the model's shapes: column sums of the autoencoder's [64 x 196, C]
// output gradients (the bias gradients, C = 64 tiny and 512 paper) and the gradient norm of a
// 20 M-parameter flat buffer, against the STREAM ceiling (bytes: the input read once).
#include "bench_util.h"
#include "ops/reduce.h"

namespace coamd::bench {
namespace {

void column_sums(benchmark::State& state, int64_t rows, int64_t cols) {
  const Tensor in = filled({rows, cols}, "in", 0.25f), out = filled({cols}, "out", 0.0f);
  run_device(
      state, [&] { ops::column_sums(ctx(), out, in, int(rows), int(cols), true); }, 0,
      4.0 * rows * cols);
}

void l2_norm(benchmark::State& state, int64_t n) {
  const Tensor in = filled({n}, "in", 0.25f), out = filled({1}, "out", 0.0f);
  const Tensor scratch = filled({int64_t(ops::l2_norm_scratch_size(n))}, "scratch", 0.0f);
  run_device(state, [&] { ops::l2_norm(ctx(), out, in, scratch); }, 0, 4.0 * n);
}

const Registrar registrar([] {
  for (int64_t cols : {64, 512})
    add("column_sums", "12544x" + std::to_string(cols), "coamd",
        [cols](benchmark::State& state) { column_sums(state, 64 * 196, cols); });
  add("l2_norm", "20M", "coamd", [](benchmark::State& state) { l2_norm(state, 20'000'000); });
});

}  // namespace
}  // namespace coamd::bench
