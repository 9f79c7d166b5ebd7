// Dropout (Philox mask regenerated in the backward) and the noise generators at the transformer's
// token activations and the autoencoder's [64, 196, 512] activations, against the STREAM ceiling
// (bytes: every tensor read or written once; the noise generators only write).
#include "bench_util.h"
#include "ops/dropout.h"

namespace coamd::bench {
namespace {

enum class Kind { forward, backward, add, gaussian, uniform };

void dropout(benchmark::State& state, Kind kind, int64_t rows, int64_t cols) {
  const Tensor in = filled({rows, cols}, "in", 0.25f), out = filled({rows, cols}, "out", 0.0f);
  const Tensor residual = filled({rows, cols}, "residual", 0.5f);
  const double n = 4.0 * rows * cols;
  switch (kind) {
    case Kind::forward:
      return run_device(
          state, [&] { ops::dropout_forward(ctx(), out, in, 0.1f, 7, 0); }, 0, 2 * n);
    case Kind::backward:
      return run_device(
          state, [&] { ops::dropout_backward(ctx(), out, in, 0.1f, 7, 0); }, 0, 2 * n);
    case Kind::add:  // the autoencoder's resblock: out = residual + dropout(in)
      return run_device(
          state, [&] { ops::dropout_add_forward(ctx(), out, residual, in, 0.1f, 7, 0); }, 0,
          3 * n);
    case Kind::gaussian:
      return run_device(
          state, [&] { ops::gaussian_noise(ctx(), out, 7, 0, 0.0f, 1.0f); }, 0, n);
    case Kind::uniform:
      return run_device(
          state, [&] { ops::uniform_noise(ctx(), out, 7, 0, 0.0f, 1.0f); }, 0, n);
  }
}

const Registrar registrar([] {
  const std::pair<Kind, const char*> kinds[] = {{Kind::forward, "dropout_forward"},
                                                {Kind::backward, "dropout_backward"},
                                                {Kind::add, "dropout_add_forward"},
                                                {Kind::gaussian, "gaussian_noise"},
                                                {Kind::uniform, "uniform_noise"}};
  // [rows, cols] and the shape's name: transformer tokens, then AE frames (64 x 196 x 512).
  const std::tuple<int64_t, int64_t, const char*> shapes[] = {
      {1568, 1024, "1568x1024"}, {6272, 1024, "6272x1024"}, {64 * 196, 512, "64x196x512"}};
  for (const auto& [kind, name] : kinds)
    for (const auto& [rows, cols, shape] : shapes)
      add(name, shape, "coamd", [kind = kind, rows = rows, cols = cols](benchmark::State& state) {
        dropout(state, kind, rows, cols);
      });
});

}  // namespace
}  // namespace coamd::bench
