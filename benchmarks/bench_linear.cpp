// Linear layers at the transformer's shapes (6272 tokens, width 1024; MLP 1024 -> 4096 over 1568
// rows), forward (GEMM + bias) and backward (data and weight GEMMs + bias sums), against the
// same GEMMs in OpenBLAS.
#include <map>

#include "bench_util.h"
#include "ops/linear.h"

namespace coamd::bench {
namespace {

// The GEMMs of linear_forward / linear_backward (weights [out, in]).
std::vector<PeerGemm> peer_gemms(size_t rows, size_t in, size_t out, bool backward) {
  if (!backward) return {{dense_gemm(Trans::no, Trans::yes, rows, out, in), 0.0f, 1}};
  return {{dense_gemm(Trans::no, Trans::no, rows, in, out), 0.0f, 1},
          {dense_gemm(Trans::yes, Trans::no, out, in, rows), 1.0f, 1}};
}

double flops(size_t rows, size_t in, size_t out, bool backward) {
  return (backward ? 4.0 : 2.0) * rows * in * out;
}

void linear(benchmark::State& state, int64_t rows, int64_t in_f, int64_t out_f, bool backward) {
  const Tensor x = filled({rows, in_f}, "in", 0.01f), w = filled({out_f, in_f}, "weight", 0.01f);
  const Tensor b = filled({out_f}, "bias", 0.0f), y = filled({rows, out_f}, "out", 0.0f);
  const Tensor dx = filled({rows, in_f}, "d_in", 0.0f);
  const Tensor dw = filled({out_f, in_f}, "d_weight", 0.0f), db = filled({out_f}, "d_bias", 0.0f);
  const double f = flops(rows, in_f, out_f, backward);
  if (!backward)
    run_device(
        state, [&] { ops::linear_forward(ctx(), y, x, w, b); }, f, 0);
  else
    run_device(
        state, [&] { ops::linear_backward(ctx(), dx, dw, db, y, x, w); }, f, 0);
}

// linear_forward with the weight in a ParamStore (param: its packing is cached while the weight
// is unchanged, gemm_cpu.h) or in a plain tensor holding the same values (plain: packed per call).
void linear_weight(benchmark::State& state, int64_t rows, int64_t in_f, int64_t out_f,
                   bool param) {
  ParamStore store;
  store.add("weight", {out_f, in_f});
  store.allocate(ctx());
  fill(ctx(), store.param(0), 0.01f);
  const Tensor w = param ? store.param(0) : filled({out_f, in_f}, "weight", 0.01f);
  const Tensor x = filled({rows, in_f}, "in", 0.01f), b = filled({out_f}, "bias", 0.0f);
  const Tensor y = filled({rows, out_f}, "out", 0.0f);
  const auto call = [&] { ops::linear_forward(ctx(), y, x, w, b); };
  run_device(state, call, flops(rows, in_f, out_f, false), 0);
  // The label: device time per kernel of one more call (the pack kernel is absent when cached).
  call();
  std::map<std::string, double> ms;
  for (const KernelTiming& t : ctx().take_timings()) ms[t.name] += t.milliseconds;
  std::string label;
  for (const auto& [name, time] : ms)
    label += (label.empty() ? "" : ", ") + name + " " + std::to_string(time).substr(0, 5) + " ms";
  state.SetLabel(label);
}

const Registrar weight_registrar([] {
  const int64_t shapes[][3] = {{49, 1536, 512}, {6272, 1024, 1024}};
  for (const auto& s : shapes) {
    const int64_t rows = s[0], in_f = s[1], out_f = s[2];
    const std::string shape =
        std::to_string(rows) + "x" + std::to_string(in_f) + "->" + std::to_string(out_f);
    for (bool param : {true, false})
      add("linear_forward_weight", shape, param ? "param" : "plain",
          [=](benchmark::State& state) { linear_weight(state, rows, in_f, out_f, param); });
    add("linear_forward_weight", shape, "openblas", [=](benchmark::State& state) {
      run_openblas(state, peer_gemms(rows, in_f, out_f, false), 0);
    });
  }
});

const Registrar registrar([] {
  const int64_t shapes[][3] = {{6272, 1024, 1024}, {1568, 1024, 4096}};
  for (bool backward : {false, true})
    for (const auto& s : shapes) {
      const int64_t rows = s[0], in_f = s[1], out_f = s[2];
      const std::string op = backward ? "linear_backward" : "linear_forward";
      const std::string shape =
          std::to_string(rows) + "x" + std::to_string(in_f) + "->" + std::to_string(out_f);
      add(op, shape, "coamd",
          [=](benchmark::State& state) { linear(state, rows, in_f, out_f, backward); });
      add(op, shape, "openblas", [=](benchmark::State& state) {
        run_openblas(state, peer_gemms(rows, in_f, out_f, backward), 0);
      });
    }
});

}  // namespace
}  // namespace coamd::bench
