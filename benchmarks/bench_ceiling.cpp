// The machine's ceilings, measured in the same run as the ops: peak FP32 FMA throughput of two
// threads (independent AVX-512 or AVX2 FMA chains) and STREAM triad bandwidth of two threads.
#include <immintrin.h>

#include <thread>

#include "bench_util.h"

namespace coamd::bench {
namespace {

constexpr int kThreads = 2;
constexpr long kFmaRounds = 20'000'000;
constexpr int kChains = 16;  // enough independent accumulators to cover FMA latency x ports

__attribute__((target("avx512f"))) float fma_loop_avx512(long rounds) {
  __m512 acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = _mm512_set1_ps(static_cast<float>(i));
  const __m512 x = _mm512_set1_ps(0.999999f), y = _mm512_set1_ps(1e-7f);
  for (long r = 0; r < rounds; ++r)
    for (int i = 0; i < kChains; ++i) acc[i] = _mm512_fmadd_ps(acc[i], x, y);
  __m512 sum = acc[0];
  for (int i = 1; i < kChains; ++i) sum = _mm512_add_ps(sum, acc[i]);
  return _mm512_reduce_add_ps(sum);
}

__attribute__((target("avx2,fma"))) float fma_loop_avx2(long rounds) {
  __m256 acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = _mm256_set1_ps(static_cast<float>(i));
  const __m256 x = _mm256_set1_ps(0.999999f), y = _mm256_set1_ps(1e-7f);
  for (long r = 0; r < rounds; ++r)
    for (int i = 0; i < kChains; ++i) acc[i] = _mm256_fmadd_ps(acc[i], x, y);
  __m256 sum = acc[0];
  for (int i = 1; i < kChains; ++i) sum = _mm256_add_ps(sum, acc[i]);
  float lanes[8];
  _mm256_storeu_ps(lanes, sum);
  return lanes[0];
}

template <class F>
void on_threads(const F& f) {
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) threads.emplace_back(f, t);
  for (auto& t : threads) t.join();
}

void fma_peak(benchmark::State& state) {
  const bool avx512 = __builtin_cpu_supports("avx512f");
  const double lanes = avx512 ? 16 : 8;
  volatile float sink = 0;
  run_host(
      state,
      [&] {
        on_threads(
            [&](int) { sink = avx512 ? fma_loop_avx512(kFmaRounds) : fma_loop_avx2(kFmaRounds); });
      },
      2.0 * kThreads * kFmaRounds * kChains * lanes, 0);
  state.SetLabel(avx512 ? "avx512" : "avx2");
}

void stream_triad(benchmark::State& state) {
  const size_t n = size_t{20} << 20;  // 80 MiB per array, far beyond the caches
  std::vector<float> a(n, 0.0f), b(n, 1.0f), c(n, 2.0f);
  const float s = 3.0f;
  run_host(
      state,
      [&] {
        on_threads([&](int t) {
          const size_t lo = n * t / kThreads, hi = n * (t + 1) / kThreads;
          for (size_t i = lo; i < hi; ++i) a[i] = b[i] + s * c[i];
        });
      },
      0, 3.0 * 4.0 * n);
  benchmark::DoNotOptimize(a.data());
}

const Registrar registrar([] {
  add("ceiling", "fma_peak", "host", fma_peak);
  add("ceiling", "stream_triad", "host", stream_triad);
});

}  // namespace
}  // namespace coamd::bench
