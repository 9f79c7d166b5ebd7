// AdamW steps over one flat parameter store: the autoencoder's 19 M parameters (without and with
// gradient-norm clipping) and the generator's ~100 M, plus the parameter EMA at 19 M. Against the
// STREAM ceiling; bytes per element: params, m and v read and written, grads read (7 x 4), plus
// one more read of the grads for the clipping norm; the EMA reads both and writes the EMA (3 x 4).
#include "bench_util.h"
#include "train/optimizer.h"

namespace coamd::bench {
namespace {

// A store with every parameter in one entry: the optimizer works on the flat buffers anyway.
struct Store {
  ParamStore store;
  explicit Store(int64_t parameters) {
    store.add("flat", {parameters});
    store.allocate(ctx());
    fill(ctx(), store.flat_params(), 0.25f);
    fill(ctx(), store.flat_grads(), 0.01f);
  }
};

void adamw(benchmark::State& state, int64_t parameters, float max_grad_norm) {
  Store s(parameters);
  train::AdamWConfig config;
  config.weight_decay = 0.01f;
  config.max_grad_norm = max_grad_norm;
  train::AdamW optimizer(ctx(), s.store, config);
  const double n = 4.0 * static_cast<double>(s.store.size());
  run_device(
      state, [&] { optimizer.step(ctx(), 1e-4f); }, 0, (max_grad_norm > 0 ? 8 : 7) * n);
}

void ema(benchmark::State& state, int64_t parameters) {
  Store s(parameters);
  const Tensor shadow = filled(s.store.flat_params().shape, "ema", 0.25f);
  run_device(
      state, [&] { train::ema_update(ctx(), shadow, s.store.flat_params(), 0.999f); }, 0,
      3 * 4.0 * static_cast<double>(s.store.size()));
}

const Registrar registrar([] {
  add("adamw_step", "19M", "coamd",
      [](benchmark::State& state) { adamw(state, 19'000'000, 0.0f); });
  add("adamw_step", "19M_clipped", "coamd",
      [](benchmark::State& state) { adamw(state, 19'000'000, 1.0f); });
  add("adamw_step", "100M", "coamd",
      [](benchmark::State& state) { adamw(state, 100'000'000, 0.0f); });
  add("ema_update", "19M", "coamd", [](benchmark::State& state) { ema(state, 19'000'000); });
});

}  // namespace
}  // namespace coamd::bench
