// The autoencoder's 1-D convolution (batch 64, 196 frames, 512 -> 512 channels (paper) and
// 64 -> 64 (tiny), kernel 3, padding 1): one GEMM per tap forward, GEMMs + col2im backward; the
// peer is OpenBLAS on the im2col GEMM alone (the lowering is coamd's extra cost).
#include "bench_util.h"
#include "ops/conv1d.h"

namespace coamd::bench {
namespace {

void conv1d(benchmark::State& state, const ops::Conv1dShape& s, bool backward) {
  const int64_t rows_out = int64_t{s.batch} * s.length_out();
  const int64_t taps = int64_t{s.kernel} * s.channels_in;
  const Tensor in = filled({s.batch, s.length_in, s.channels_in}, "in", 0.01f);
  const Tensor d_in = filled({s.batch, s.length_in, s.channels_in}, "d_in", 0.0f);
  const Tensor out = filled({s.batch, s.length_out(), s.channels_out}, "out", 0.0f);
  const Tensor w = filled({s.channels_out, s.kernel, s.channels_in}, "weight", 0.01f);
  const Tensor dw = filled({s.channels_out, s.kernel, s.channels_in}, "d_weight", 0.0f);
  const Tensor b = filled({s.channels_out}, "bias", 0.0f),
               db = filled({s.channels_out}, "d_bias", 0.0f);
  const Tensor ws =
      filled({static_cast<int64_t>(std::max<size_t>(1, ops::conv1d_workspace_size(s)))},
             "workspace", 0.0f);
  const double f = (backward ? 4.0 : 2.0) * rows_out * s.channels_out * taps;
  if (!backward)
    run_device(
        state, [&] { ops::conv1d_forward(ctx(), s, out, in, w, b, ws); }, f, 0);
  else
    run_device(
        state, [&] { ops::conv1d_backward(ctx(), s, d_in, dw, db, out, in, w, ws); }, f, 0);
}

const Registrar registrar([] {
  for (int channels : {512, 64}) {
    ops::Conv1dShape s{64, 196, channels, channels, 3};
    s.padding = 1;
    const size_t rows = size_t{64} * 196, c = size_t(channels), taps = 3 * c;
    const std::string shape = "64x196x" + std::to_string(channels) + "_k3";
    for (bool backward : {false, true}) {
      const std::string op = backward ? "conv1d_backward" : "conv1d_forward";
      add(op, shape, "coamd", [=](benchmark::State& state) { conv1d(state, s, backward); });
      std::vector<PeerGemm> peer = {{dense_gemm(Trans::no, Trans::yes, rows, c, taps), 0.0f, 1}};
      if (backward)
        peer = {{dense_gemm(Trans::no, Trans::no, rows, taps, c), 0.0f, 1},
                {dense_gemm(Trans::yes, Trans::no, c, taps, rows), 1.0f, 1}};
      add(op, shape, "openblas", [=](benchmark::State& state) { run_openblas(state, peer, 0); });
    }
  }
});

}  // namespace
}  // namespace coamd::bench
