// Multi-head attention of the generator's transformer (batch 32, 49 tokens, 16 heads of 64),
// forward and backward, without dropout; GFLOP/s counts the batched GEMMs (2 forward, 4
// backward, each 2 L^2 Dh per head) against the FMA ceiling.
#include "bench_util.h"
#include "ops/attention.h"

namespace coamd::bench {
namespace {

void attention(benchmark::State& state, const ops::AttentionShape& s, bool backward) {
  const int64_t width = int64_t{s.heads} * s.head_dim;
  auto t = [&](const char* name) { return filled({s.batch, s.length, width}, name, 0.01f); };
  const Tensor q = t("q"), k = t("k"), v = t("v"), out = t("out");
  const Tensor dq = t("d_q"), dk = t("d_k"), dv = t("d_v");
  const Tensor probs = filled({s.batch, s.heads, s.length, s.length}, "probs", 0.0f);
  const Tensor ws =
      filled({static_cast<int64_t>(ops::attention_workspace_size(s, 0.0f))}, "workspace", 0.0f);
  const Tensor lengths = make_tensor(ctx(), {s.batch}, "lengths", DType::i32);
  upload(ctx(), lengths, std::vector<int32_t>(s.batch, s.length));
  const double gemm = 2.0 * s.batch * s.heads * s.length * s.length * s.head_dim;
  if (!backward)
    run_device(
        state, [&] { ops::attention_forward(ctx(), s, out, probs, ws, q, k, v, lengths, 0.0f, 0); },
        2 * gemm, 0);
  else
    run_device(
        state,
        [&] {
          ops::attention_backward(ctx(), s, dq, dk, dv, ws, out, q, k, v, probs, lengths, 0.0f, 0);
        },
        4 * gemm, 0);
}

const Registrar registrar([] {
  ops::AttentionShape s;
  s.batch = 32;
  s.length = 49;
  s.heads = 16;
  s.head_dim = 64;
  for (bool backward : {false, true})
    add(backward ? "attention_backward" : "attention_forward", "32x49_16x64", "coamd",
        [=](benchmark::State& state) { attention(state, s, backward); });
});

}  // namespace
}  // namespace coamd::bench
