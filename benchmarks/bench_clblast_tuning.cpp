// CLBlast with its own database parameters against CLBlast with the tuned ones (the shipped
// entry for this device, or COAMD_CLBLAST_TUNING's), and OpenBLAS, at the shapes tune-gemm times
// by default (A W^T, the linear layer's forward). Each benchmark overrides the parameters first,
// so CLBlast rebuilds its program in the warm-up calls.
#include <cstdlib>

#include "bench_util.h"
#include "blas/clblast_tuning.h"

namespace coamd::bench {
namespace {

void clblast_gemm(benchmark::State& state, const PeerGemm& g, bool tuned) {
  ensure_clblast_tuning(ctx());
  if (tuned) {
    const char* file = std::getenv("COAMD_CLBLAST_TUNING");
    const auto chosen = choose_clblast_tuning(ctx(), file != nullptr ? file : "");
    if (!chosen) {
      state.SkipWithError("no CLBlast tuning for this device (shipped table or COAMD_CLBLAST_TUNING)");
      return;
    }
    apply_clblast_tuning(ctx(), chosen->tuning, chosen->source);
  } else {
    apply_clblast_tuning(ctx(), clblast_database_tuning(ctx()), "CLBlast's database");
  }
  const Tensor a = filled({static_cast<int64_t>(g.a_size())}, "A", 0.01f);
  const Tensor b = filled({static_cast<int64_t>(g.b_size())}, "B", 0.01f);
  const Tensor c = filled({static_cast<int64_t>(g.c_size())}, "C", 0.01f);
  run_device(
      state, [&] { gemm_on(GemmBackend::clblast, ctx(), g.shape, 1.0f, a, b, 0.0f, c); },
      g.flops(), 4.0 * (g.a_size() + g.b_size() + g.c_size()));
}

const Registrar registrar([] {
  for (const char* text : {"6272x1024x1024", "49x512x1536", "1024x1024x1024"}) {
    const TuneShape s = parse_tune_shape(text);
    const PeerGemm g{dense_gemm(s.trans_a, s.trans_b, s.m, s.n, s.k), 0.0f, 1};
    const std::string shape = tune_shape_name(s);
    add("clblast_tuning", shape, "clblast_database",
        [g](benchmark::State& state) { clblast_gemm(state, g, false); });
    add("clblast_tuning", shape, "clblast_tuned",
        [g](benchmark::State& state) { clblast_gemm(state, g, true); });
    add("clblast_tuning", shape, "openblas", [g](benchmark::State& state) {
      run_openblas(state, {g}, 4.0 * (g.a_size() + g.b_size() + g.c_size()));
    });
  }
});

}  // namespace
}  // namespace coamd::bench
