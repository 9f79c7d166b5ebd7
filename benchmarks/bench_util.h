// Benchmark harness: device work is timed with OpenCL profiling events (a marker before and after
// the enqueued work, so every kernel a call issues is inside the interval) after warm-up calls
// that compile kernels and fault pages in; host peers are timed with a steady clock. Each result
// carries GFLOP/s and GB/s counters. Names are "<op>/<shape>/<implementation>", which
// scripts/bench.sh turns into one table (implementations openblas and eigen are peers, ceiling/*
// are the machine's limits measured in the same run).
#pragma once

#include <benchmark/benchmark.h>
#include <cblas.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <random>
#include <stdexcept>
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

// Seconds each benchmark runs at least: 0.3, or COAMD_BENCH_MIN_TIME (scripts/bench.sh's short
// probes of the peer's settings). A per-benchmark MinTime overrides --benchmark_min_time, so the
// flag alone cannot shorten these runs.
inline double min_time() {
  const char* value = std::getenv("COAMD_BENCH_MIN_TIME");
  const double seconds = value ? std::strtod(value, nullptr) : 0.0;
  return seconds > 0 ? seconds : 0.3;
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
      ->MinTime(min_time());
}

// Registration at static-initialisation time, one per bench_<op>.cpp.
struct Registrar {
  explicit Registrar(const std::function<void()>& f) { f(); }
};

// The OpenBLAS peer of a sequence of GEMMs (dense operands, `batch` items each), timed as one
// call; threads come from OPENBLAS_NUM_THREADS, the core type from OPENBLAS_CORETYPE (or
// OpenBLAS's detection), both chosen by scripts/bench.sh.
struct PeerGemm {
  GemmShape shape;
  float beta = 0.0f;
  size_t batch = 1;
  size_t a_size() const { return shape.m * shape.k; }
  size_t b_size() const { return shape.k * shape.n; }
  size_t c_size() const { return shape.m * shape.n; }
  double flops() const { return 2.0 * shape.m * shape.n * shape.k * batch; }
};

// Benchmark operands: uniform in [-1, 1) from a fixed seed, so that coamd and the peer multiply
// the same values and the peer's result can be checked on the inputs it is timed on.
inline std::vector<float> operand_values(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  std::vector<float> values(n);
  for (float& v : values) v = uniform(rng);
  return values;
}

// Seeds of operand 0, 1, 2 (A, B, C) of the j-th GEMM of a benchmark, for coamd and the peer.
inline unsigned operand_seed(size_t gemm, int operand) {
  return static_cast<unsigned>(3 * gemm + operand + 1);
}

inline Tensor uploaded(const std::vector<float>& values, const std::string& name) {
  Tensor t = make_tensor(ctx(), {static_cast<int64_t>(values.size())}, name);
  upload(ctx(), t, values);
  return t;
}

// Throws unless OpenBLAS's C = A B + beta C0 matches coamd's GEMM on the same operands: a core
// type that the CPU cannot run or that OpenBLAS misapplies crashes or gives wrong results, and
// scripts/bench.sh excludes a core type with either. Both sum in float over k in different
// orders, so they differ by ~1e-6 of max |C|; a wrong kernel differs by O(max |C|).
inline void check_against_coamd(const PeerGemm& g, const std::vector<float>& a,
                                const std::vector<float>& b, const std::vector<float>& c0,
                                const std::vector<float>& peer_c) {
  const Tensor ta = uploaded(a, "A"), tb = uploaded(b, "B"), tc = uploaded(c0, "C");
  gemm_strided_batched(ctx(), g.shape, 1.0f, ta, g.a_size(), tb, g.b_size(), g.beta, tc, g.c_size(),
                       g.batch);
  const std::vector<float> ours = download(ctx(), tc);
  double worst = 0, scale = 0;
  for (size_t i = 0; i < ours.size(); ++i) {
    const double diff = std::abs(static_cast<double>(peer_c[i]) - ours[i]);
    worst = std::isfinite(diff) ? std::max(worst, diff) : INFINITY;
    scale = std::max(scale, std::abs(static_cast<double>(ours[i])));
  }
  if (!(worst <= 1e-4 * std::max(scale, 1.0)))
    throw std::runtime_error("OpenBLAS (" + std::string(openblas_get_corename()) +
                             ") differs from coamd's GEMM: max |diff| " + std::to_string(worst) +
                             " at max |C| " + std::to_string(scale));
}

// Each GEMM is checked against coamd's once, then the sequence is timed; the label names the core
// type and threads OpenBLAS ran with.
inline void run_openblas(benchmark::State& state, const std::vector<PeerGemm>& gemms,
                         double bytes) {
  auto tr = [](Trans t) { return t == Trans::yes ? CblasTrans : CblasNoTrans; };
  std::vector<std::vector<float>> operands;
  double flops = 0;
  for (size_t j = 0; j < gemms.size(); ++j) {
    const PeerGemm& g = gemms[j];
    operands.push_back(operand_values(g.a_size() * g.batch, operand_seed(j, 0)));
    operands.push_back(operand_values(g.b_size() * g.batch, operand_seed(j, 1)));
    operands.push_back(operand_values(g.c_size() * g.batch, operand_seed(j, 2)));
    flops += g.flops();
  }
  const auto call = [&](size_t j, std::vector<float>& c) {
    const PeerGemm& g = gemms[j];
    const GemmShape& s = g.shape;
    for (size_t i = 0; i < g.batch; ++i)
      cblas_sgemm(CblasRowMajor, tr(s.trans_a), tr(s.trans_b), s.m, s.n, s.k, 1.0f,
                  operands[3 * j].data() + i * g.a_size(), s.lda,
                  operands[3 * j + 1].data() + i * g.b_size(), s.ldb, g.beta,
                  c.data() + i * g.c_size(), s.ldc);
  };
  for (size_t j = 0; j < gemms.size(); ++j) {
    std::vector<float> c = operands[3 * j + 2];
    call(j, c);
    check_against_coamd(gemms[j], operands[3 * j], operands[3 * j + 1], operands[3 * j + 2], c);
  }
  run_host(
      state,
      [&] {
        for (size_t j = 0; j < gemms.size(); ++j) call(j, operands[3 * j + 2]);
      },
      flops, bytes);
  state.SetLabel(std::string(openblas_get_corename()) + " " +
                 std::to_string(openblas_get_num_threads()) + "t");
}

// A device tensor filled with a constant (benchmarks measure speed, not values).
inline Tensor filled(const Shape& shape, const std::string& name, float value) {
  Tensor t = make_tensor(ctx(), shape, name);
  fill(ctx(), t, value);
  return t;
}

}  // namespace coamd::bench
