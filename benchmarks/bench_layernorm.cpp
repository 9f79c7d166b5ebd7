// LayerNorm over the transformer's activations (6272 tokens x width 1024), forward and backward,
// against the STREAM ceiling (bytes: every tensor read or written once). The adaLN-modulated LN of
// the DiT blocks (32 or 128 samples x 49 tokens, shift and scale read in place from a
// [B, 6 x 1024] projection) runs as the one fused op ("coamd") and as layernorm + modulate ("unfused"), both
// credited with the fused op's bytes, so their % of STREAM compare directly.
#include "bench_util.h"
#include "ops/layernorm.h"
#include "ops/modulate.h"

namespace coamd::bench {
namespace {

void layernorm(benchmark::State& state, int64_t rows, int64_t cols, bool backward) {
  const Tensor in = filled({rows, cols}, "in", 0.25f), out = filled({rows, cols}, "out", 0.0f);
  const Tensor mean = filled({rows}, "mean", 0.0f), rstd = filled({rows}, "rstd", 1.0f);
  const Tensor w = filled({cols}, "weight", 1.0f), b = filled({cols}, "bias", 0.0f);
  const Tensor dw = filled({cols}, "d_weight", 0.0f), db = filled({cols}, "d_bias", 0.0f);
  const double n = 4.0 * rows * cols;
  if (!backward)
    run_device(
        state, [&] { ops::layernorm_forward(ctx(), out, mean, rstd, in, w, b, 1e-5f); }, 0, 2 * n);
  else  // d_in = out, d_out = in: reads d_out and in, writes d_in
    run_device(
        state, [&] { ops::layernorm_backward(ctx(), out, dw, db, in, in, mean, rstd, w); }, 0,
        3 * n);
}

void modulated(benchmark::State& state, int64_t batch, int64_t tokens, int64_t width, bool backward,
               bool fused) {
  const Shape x_shape{batch, tokens, width};
  const Tensor x = filled(x_shape, "x", 0.25f), y = filled(x_shape, "y", 0.5f);
  const Tensor z = filled(x_shape, "z", 0.0f), ln = filled(x_shape, "ln", 0.0f);
  const Tensor d_ln = filled(x_shape, "d_ln", 0.0f);
  const Tensor ada = filled({batch, 6 * width}, "adaln", 0.1f);
  const Tensor d_ada = filled({batch, 6 * width}, "d_adaln", 0.0f);
  const Tensor mean = filled({batch * tokens}, "mean", 0.0f);
  const Tensor rstd = filled({batch * tokens}, "rstd", 1.0f);
  auto chunk = [&](const Tensor& t, int j) {
    return t.view(size_t(j) * width, {batch, width}, t.name + " chunk");
  };
  const int64_t stride = 6 * width;
  const ops::Modulation mod{chunk(ada, 0), chunk(ada, 1), stride};
  const ops::Modulation d_mod{chunk(d_ada, 0), chunk(d_ada, 1), stride};
  const double n = 4.0 * batch * tokens * width, c = 4.0 * batch * width;
  if (!backward)  // reads x, shift, scale; writes out
    run_device(
        state,
        [&] {
          if (fused) return ops::layernorm_forward(ctx(), z, mean, rstd, x, mod, 1e-6f);
          ops::layernorm_forward(ctx(), ln, mean, rstd, x, Tensor(), Tensor(), 1e-6f);
          ops::modulate_forward(ctx(), z, ln, mod.shift, mod.scale, stride);
        },
        0, 2 * n + 2 * c);
  else  // reads d_out = y, x, scale; writes d_in = z, d_shift, d_scale
    run_device(
        state,
        [&] {
          if (fused) return ops::layernorm_backward(ctx(), z, d_mod, y, x, mean, rstd, mod);
          ops::modulate_backward(ctx(), d_ln, d_mod.shift, d_mod.scale, y, ln, mod.scale, stride);
          ops::layernorm_backward(ctx(), z, Tensor(), Tensor(), d_ln, x, mean, rstd, Tensor());
        },
        0, 3 * n + 3 * c);
}

const Registrar registrar([] {
  for (bool backward : {false, true}) {
    add(backward ? "layernorm_backward" : "layernorm_forward", "6272x1024", "coamd",
        [backward](benchmark::State& state) { layernorm(state, 6272, 1024, backward); });
    for (int64_t batch : {32, 128})
      for (bool fused : {true, false})
        add(backward ? "layernorm_modulated_backward" : "layernorm_modulated_forward",
            std::to_string(batch) + "x49x1024", fused ? "coamd" : "unfused",
            [backward, fused, batch](benchmark::State& state) {
              modulated(state, batch, 49, 1024, backward, fused);
            });
  }
});

}  // namespace
}  // namespace coamd::bench
