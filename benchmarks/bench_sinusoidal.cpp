// Fixed sinusoidal tables: positions for 196 frames x 512 channels (the recognizer's streams)
// and the 256-d timestep embedding of 128 samples, and of the flow head's rows in generation (98
// per ODE step at the first step of a guided 196-frame motion at batch 1; 1 and 2 where all rows
// share t). Write-only, against the STREAM ceiling (bytes:
// the output, plus t for the timestep embedding); both are small, so launch cost shows.
#include "bench_util.h"
#include "ops/sinusoidal.h"

namespace coamd::bench {
namespace {

void positions(benchmark::State& state, int64_t length, int64_t dim) {
  const Tensor out = filled({length, dim}, "out", 0.0f);
  run_device(
      state, [&] { ops::sinusoidal_positions(ctx(), out); }, 0, 4.0 * length * dim);
}

void timestep(benchmark::State& state, int64_t n, int64_t dim) {
  const Tensor t = filled({n}, "t", 0.5f), out = filled({n, dim}, "out", 0.0f);
  run_device(
      state, [&] { ops::timestep_embedding(ctx(), out, t); }, 0, 4.0 * n * (dim + 1));
}

const Registrar registrar([] {
  add("sinusoidal_positions", "196x512", "coamd",
      [](benchmark::State& state) { positions(state, 196, 512); });
  add("timestep_embedding", "128x256", "coamd",
      [](benchmark::State& state) { timestep(state, 128, 256); });
  for (const int64_t n : {1, 2, 98})
    add("timestep_embedding", std::to_string(n) + "x256", "coamd",
        [n](benchmark::State& state) { timestep(state, n, 256); });
});

}  // namespace
}  // namespace coamd::bench
