// Benchmark harness: device work is timed with OpenCL profiling events (a marker before and after
// the enqueued work, so every kernel a call issues is inside the interval) after warm-up calls
// that compile kernels and fault pages in; host peers are timed with a steady clock. Each result
// carries GFLOP/s and GB/s counters. Names are "<op>/<shape>/<implementation>", which
// scripts/bench.sh turns into one table (implementations openblas and eigen are peers, ceiling/*
// are the machine's limits measured in the same run).
#pragma once

#include <benchmark/benchmark.h>
#include <cblas.h>

#include <chrono>
#include <functional>
#include <string>
#include <vector>

#include "blas/gemm.h"
#include "runtime/context.h"

namespace coamd::bench {

// One profiling context for the whole process (COAMD_DEVICE picks the device).
inline Context& ctx() {
  static Context context(ContextOptions{"", true});
  return context;
}

inline void set_rates(benchmark::State& state, double seconds, double flops, double bytes) {
  const double per_iteration = seconds / static_cast<double>(state.iterations());
  state.counters["GFLOPs"] = flops > 0 ? flops / per_iteration * 1e-9 : 0.0;
  state.counters["GBs"] = bytes > 0 ? bytes / per_iteration * 1e-9 : 0.0;
}

// Times `enqueue` (which queues device work) between two markers on the in-order queue.
inline void run_device(benchmark::State& state, const std::function<void()>& enqueue, double flops,
                       double bytes) {
  Context& c = ctx();
  for (int i = 0; i < 2; ++i) enqueue();
  c.take_timings();  // waits, and drops the per-kernel events the warm-up recorded
  double total = 0;
  for (auto _ : state) {
    cl::Event start, end;
    check_cl(c.queue().enqueueMarkerWithWaitList(nullptr, &start), "clEnqueueMarker", "bench");
    enqueue();
    check_cl(c.queue().enqueueMarkerWithWaitList(nullptr, &end), "clEnqueueMarker", "bench");
    c.take_timings();
    const cl_ulong t0 = start.getProfilingInfo<CL_PROFILING_COMMAND_END>();
    const cl_ulong t1 = end.getProfilingInfo<CL_PROFILING_COMMAND_END>();
    const double seconds = static_cast<double>(t1 - t0) * 1e-9;
    state.SetIterationTime(seconds);
    total += seconds;
  }
  set_rates(state, total, flops, bytes);
}

// Times a host function (a peer library, a ceiling probe) with a steady clock.
inline void run_host(benchmark::State& state, const std::function<void()>& fn, double flops,
                     double bytes) {
  fn();
  double total = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(seconds);
    total += seconds;
  }
  set_rates(state, total, flops, bytes);
}

// Registers "<op>/<shape>/<impl>" with manual (event or clock) timing in milliseconds. `body` runs
// once per benchmark run, so operands are allocated only when the benchmark is selected; an
// error skips that benchmark (reported in the output) instead of ending the run.
inline void add(const std::string& op, const std::string& shape, const std::string& impl,
                std::function<void(benchmark::State&)> body) {
  benchmark::RegisterBenchmark((op + "/" + shape + "/" + impl).c_str(),
                               [body](benchmark::State& state) {
                                 try {
                                   body(state);
                                 } catch (const std::exception& e) {
                                   state.SkipWithError(e.what());
                                 }
                               })
      ->UseManualTime()
      ->Unit(benchmark::kMillisecond)
      ->MinTime(0.3);
}

// Registration at static-initialisation time, one per bench_<op>.cpp.
struct Registrar {
  explicit Registrar(const std::function<void()>& f) { f(); }
};

// The OpenBLAS peer of a sequence of GEMMs (dense operands, `batch` items each), timed as one
// call; threads come from OPENBLAS_NUM_THREADS.
struct PeerGemm {
  GemmShape shape;
  float beta = 0.0f;
  size_t batch = 1;
  size_t a_size() const { return shape.m * shape.k; }
  size_t b_size() const { return shape.k * shape.n; }
  size_t c_size() const { return shape.m * shape.n; }
  double flops() const { return 2.0 * shape.m * shape.n * shape.k * batch; }
};

inline void run_openblas(benchmark::State& state, const std::vector<PeerGemm>& gemms,
                         double bytes) {
  auto tr = [](Trans t) { return t == Trans::yes ? CblasTrans : CblasNoTrans; };
  std::vector<std::vector<float>> operands;
  double flops = 0;
  for (const PeerGemm& g : gemms) {
    operands.emplace_back(g.a_size() * g.batch, 0.01f);
    operands.emplace_back(g.b_size() * g.batch, 0.01f);
    operands.emplace_back(g.c_size() * g.batch, 0.01f);
    flops += g.flops();
  }
  run_host(
      state,
      [&] {
        for (size_t j = 0; j < gemms.size(); ++j) {
          const PeerGemm& g = gemms[j];
          const GemmShape& s = g.shape;
          for (size_t i = 0; i < g.batch; ++i)
            cblas_sgemm(CblasRowMajor, tr(s.trans_a), tr(s.trans_b), s.m, s.n, s.k, 1.0f,
                        operands[3 * j].data() + i * g.a_size(), s.lda,
                        operands[3 * j + 1].data() + i * g.b_size(), s.ldb, g.beta,
                        operands[3 * j + 2].data() + i * g.c_size(), s.ldc);
        }
      },
      flops, bytes);
}

// A device tensor filled with a constant (benchmarks measure speed, not values).
inline Tensor filled(const Shape& shape, const std::string& name, float value) {
  Tensor t = make_tensor(ctx(), shape, name);
  fill(ctx(), t, value);
  return t;
}

}  // namespace coamd::bench
