// Pairwise cosine similarity of 256 motion and 256 text embeddings of 512 (InfoNCE's matrix),
// forward and backward. Its GEMMs dominate (about 30 flops per byte), so the rate is GFLOP/s
// against the FMA peak: 2 N M D flops forward, twice that backward (d_a and d_b); bytes count
// every tensor once.
#include "bench_util.h"
#include "ops/cosine_similarity.h"

namespace coamd::bench {
namespace {

void cosine_similarity(benchmark::State& state, int64_t n, int64_t d, bool backward) {
  const Tensor a = filled({n, d}, "a", 0.25f), b = filled({n, d}, "b", 0.5f);
  const Tensor a_hat = filled({n, d}, "a_normalized", 0.0f);
  const Tensor b_hat = filled({n, d}, "b_normalized", 0.0f);
  const Tensor a_norm = filled({n}, "a_norm", 1.0f), b_norm = filled({n}, "b_norm", 1.0f);
  const Tensor sim = filled({n, n}, "sim", 0.0f);
  const double flops = 2.0 * n * n * d;
  const double bytes = 4.0 * (4 * n * d + 2 * n + n * n);
  if (!backward)
    run_device(
        state,
        [&] {
          ops::cosine_similarity_forward(ctx(), sim, a_hat, b_hat, a_norm, b_norm, a, b, 1e-8f);
        },
        flops, bytes);
  else  // d_a = a, d_b = b, d_out = sim
    run_device(
        state,
        [&] { ops::cosine_similarity_backward(ctx(), a, b, sim, a_hat, b_hat, a_norm, b_norm); },
        2 * flops, bytes);
}

const Registrar registrar([] {
  for (bool backward : {false, true})
    add(backward ? "cosine_similarity_backward" : "cosine_similarity_forward", "256x256x512",
        "coamd",
        [backward](benchmark::State& state) { cosine_similarity(state, 256, 512, backward); });
});

}  // namespace
}  // namespace coamd::bench
