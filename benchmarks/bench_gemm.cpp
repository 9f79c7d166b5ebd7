// GEMM at the model's shapes: both coamd backends (CLBlast, the packed kernel; packing included)
// against OpenBLAS's cblas_sgemm (threads from OPENBLAS_NUM_THREADS) on the same operands. The
// few-row shapes of generation run with the weight B as a ParamStore parameter instead
// (packed_cached: packed once, as an inference model's weights stay packed in the pack cache).
#include "bench_util.h"

namespace coamd::bench {
namespace {

struct GemmCase {
  const char* what;  // where the shape occurs in the model
  PeerGemm gemm;
};

GemmCase make(const char* what, Trans ta, Trans tb, size_t m, size_t n, size_t k, size_t batch,
              float beta) {
  return {what, {dense_gemm(ta, tb, m, n, k), beta, batch}};
}

std::string shape_name(const GemmCase& c) {
  const GemmShape& s = c.gemm.shape;
  std::string name = std::string(c.what) + "_";
  if (c.gemm.batch > 1) name += std::to_string(c.gemm.batch) + "x";
  name += std::to_string(s.m) + "x" + std::to_string(s.n) + "x" + std::to_string(s.k) + "_";
  name += s.trans_a == Trans::yes ? "T" : "N";
  name += s.trans_b == Trans::yes ? "T" : "N";
  return name;
}

// Compulsory traffic: each operand read once, C written (and read when beta != 0).
double bytes(const PeerGemm& g) {
  return 4.0 * g.batch * (g.a_size() + g.b_size() + g.c_size() * (g.beta != 0.0f ? 2 : 1));
}

// b_as_param: B lives in a ParamStore, so the packed backend packs it once (gemm_cpu.h).
void device_gemm(benchmark::State& state, const PeerGemm& g, GemmBackend backend, bool b_as_param) {
  auto values = [&](size_t n, int operand) {
    return operand_values(n * g.batch, operand_seed(0, operand));
  };
  const Tensor a = uploaded(values(g.a_size(), 0), "A"), c = uploaded(values(g.c_size(), 2), "C");
  ParamStore store;
  store.add("B", {static_cast<int64_t>(g.b_size() * g.batch)});
  store.allocate(ctx());
  const Tensor b = b_as_param ? store.param(0) : make_tensor(ctx(), store.param(0).shape, "B");
  upload(ctx(), b, values(g.b_size(), 1));
  run_device(
      state,
      [&] {
        gemm_strided_batched_on(backend, ctx(), g.shape, 1.0f, a, g.a_size(), b, g.b_size(), g.beta,
                                c, g.c_size(), g.batch);
      },
      g.flops(), bytes(g));
}

const Registrar registrar([] {
  const Trans N = Trans::no, T = Trans::yes;
  // 6272 = 128 sequences x 49 tokens; linear weights are [out, in], so forward is A B^T, the
  // data gradient A B and the weight gradient A^T B accumulated (beta = 1). Attention: batch 32
  // x 16 heads over 49 tokens, and 32 x 8 heads over 197 frames. The AE tiny preset's conv1d
  // (width 64, kernel 3) over 32 x 64 frames: 2048 rows of 192 im2col columns; its longest
  // weight gradient (4096 rows) and its 64-item batches of 63 x 64 x 66 products.
  const GemmCase cases[] = {
      make("linear_fwd", N, T, 6272, 1024, 1024, 1, 0.0f),
      make("linear_dgrad", N, N, 6272, 1024, 1024, 1, 0.0f),
      make("linear_wgrad", T, N, 1024, 1024, 6272, 1, 1.0f),
      make("mlp_fwd", N, T, 1568, 4096, 1024, 1, 0.0f),
      make("mlp_wgrad", T, N, 4096, 1024, 1568, 1, 1.0f),
      make("head_fwd", N, T, 49, 512, 1536, 1, 0.0f),
      make("small_m_fwd", N, T, 32, 1024, 6144, 1, 0.0f),
      make("conv1d_fwd", N, T, 64 * 196, 512, 1536, 1, 0.0f),
      make("ae_conv_fwd", N, T, 2048, 64, 192, 1, 0.0f),
      make("ae_conv_dgrad", N, N, 2048, 192, 64, 1, 0.0f),
      make("ae_conv_wgrad", T, N, 64, 192, 2048, 1, 1.0f),
      make("ae_wgrad_long", T, N, 64, 198, 4096, 1, 1.0f),
      make("ae_batched", N, T, 63, 64, 66, 64, 1.0f),
      make("ae_batched", N, N, 63, 64, 66, 64, 1.0f),
      make("attn_scores", N, T, 49, 49, 64, 32 * 16, 0.0f),
      make("attn_values", N, N, 49, 64, 49, 32 * 16, 0.0f),
      make("attn_scores", N, T, 197, 197, 64, 32 * 8, 0.0f),
      make("attn_values", N, N, 197, 64, 197, 32 * 8, 0.0f),
  };
  auto add_peer = [](const std::string& shape, const PeerGemm& g) {
    add("gemm", shape, "openblas",
        [g](benchmark::State& state) { run_openblas(state, {g}, bytes(g)); });
  };
  for (const GemmCase& c : cases) {
    const std::string shape = shape_name(c);
    const PeerGemm g = c.gemm;
    for (GemmBackend backend : {GemmBackend::clblast, GemmBackend::packed})
      add("gemm", shape, gemm_backend_name(backend),
          [g, backend](benchmark::State& state) { device_gemm(state, g, backend, false); });
    add_peer(shape, g);
  }
  // Generation: one motion (batch 1) has at most 49 tokens, 98 with classifier-free guidance, a
  // few motions at once up to 392 rows; x W^T of a linear layer at the flow head's and the
  // transformer's K -> N (the small head's 1536 -> 512 as head_fwd and 512 -> 1536, the paper
  // head's 1792 -> 1792, the paper transformer's MLP 1024 -> 4096).
  const size_t kn[][2] = {{1536, 512}, {512, 1536}, {1792, 1792}, {1024, 4096}};
  for (const auto& [k, n] : kn)
    for (size_t m : {1, 8, 49, 98, 196, 392}) {
      const GemmCase c = make("gen_fwd", N, T, m, n, k, 1, 0.0f);
      const PeerGemm g = c.gemm;
      add("gemm", shape_name(c), "packed_cached",
          [g](benchmark::State& state) { device_gemm(state, g, GemmBackend::packed, true); });
      add_peer(shape_name(c), g);
    }
});

}  // namespace
}  // namespace coamd::bench
