// adaLN modulation and gated residuals of the DiT blocks at 32 or 128 samples x 49 tokens x
// width 1024, with dense per-sample conditioning rows [B, 1024], against the STREAM ceiling
// (bytes: every [B, L, C] and [B, C] tensor read or written once; the residual in place counts
// as a read and a write).
#include "bench_util.h"
#include "ops/modulate.h"

namespace coamd::bench {
namespace {

enum class Kind { modulate_forward, modulate_backward, gate_forward, gate_backward };

void modulate(benchmark::State& state, Kind kind, int64_t batch, int64_t tokens, int64_t width) {
  const Shape x_shape{batch, tokens, width}, c_shape{batch, width};
  const Tensor x = filled(x_shape, "x", 0.25f), y = filled(x_shape, "y", 0.5f);
  const Tensor z = filled(x_shape, "z", 0.0f);
  const Tensor c0 = filled(c_shape, "c0", 0.1f), c1 = filled(c_shape, "c1", 0.2f);
  const Tensor c2 = filled(c_shape, "c2", 0.0f);
  const double n = 4.0 * batch * tokens * width, c = 4.0 * batch * width;
  switch (kind) {
    case Kind::modulate_forward:  // out = z, shift = c0, scale = c1
      return run_device(
          state, [&] { ops::modulate_forward(ctx(), z, x, c0, c1); }, 0, 2 * n + 2 * c);
    case Kind::modulate_backward:  // d_x = z, d_shift = c2, d_scale = c0, d_out = y, scale = c1
      return run_device(
          state, [&] { ops::modulate_backward(ctx(), z, c2, c0, y, x, c1); }, 0, 3 * n + 3 * c);
    case Kind::gate_forward:  // residual = z, gate = c0
      return run_device(
          state, [&] { ops::gate_residual_forward(ctx(), z, x, c0); }, 0, 3 * n + c);
    case Kind::gate_backward:  // d_x = z, d_gate = c2, d_residual = y, gate = c0
      return run_device(
          state, [&] { ops::gate_residual_backward(ctx(), z, c2, y, x, c0); }, 0, 3 * n + 2 * c);
  }
}

const Registrar registrar([] {
  const std::pair<Kind, const char*> kinds[] = {{Kind::modulate_forward, "modulate_forward"},
                                                {Kind::modulate_backward, "modulate_backward"},
                                                {Kind::gate_forward, "gate_residual_forward"},
                                                {Kind::gate_backward, "gate_residual_backward"}};
  for (const auto& [kind, name] : kinds)
    for (int64_t batch : {32, 128})
      add(name, std::to_string(batch) + "x49x1024", "coamd",
          [kind = kind, batch](benchmark::State& state) {
            modulate(state, kind, batch, 49, 1024);
          });
});

}  // namespace
}  // namespace coamd::bench
