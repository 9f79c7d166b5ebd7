// Token embedding of 32 captions x 77 tokens: the forward gathers from the CLIP-sized table
// [49408, 512] (its timing includes the ids' host-side range check, one small blocking read);
// the backward scatters into a small table [1000, 512]. Against the STREAM ceiling (bytes: the
// rows gathered, the output, the ids; for the backward d_out, the ids and d_table read and
// written).
#include "bench_util.h"
#include "ops/embedding.h"

namespace coamd::bench {
namespace {

void embedding(benchmark::State& state, int64_t tokens, int64_t vocab, int64_t dim, bool backward) {
  const Tensor table = filled({vocab, dim}, "table", 0.25f);
  const Tensor rows = filled({tokens, dim}, "rows", 0.0f);
  const Tensor ids = make_tensor(ctx(), {tokens}, "ids", DType::i32);
  std::vector<int32_t> host_ids(tokens);
  for (int64_t n = 0; n < tokens; ++n) host_ids[n] = static_cast<int32_t>(n * 7919 % vocab);
  upload(ctx(), ids, host_ids);
  const double row_bytes = 4.0 * tokens * dim, id_bytes = 4.0 * tokens;
  if (!backward)
    run_device(
        state, [&] { ops::embedding_forward(ctx(), rows, table, ids); }, 0,
        2 * row_bytes + id_bytes);
  else
    run_device(
        state, [&] { ops::embedding_backward(ctx(), table, rows, ids); }, 0,
        row_bytes + id_bytes + 2 * 4.0 * vocab * dim);
}

const Registrar registrar([] {
  add("embedding_forward", "32x77_49408x512", "coamd",
      [](benchmark::State& state) { embedding(state, 32 * 77, 49408, 512, false); });
  add("embedding_backward", "32x77_1000x512", "coamd",
      [](benchmark::State& state) { embedding(state, 32 * 77, 1000, 512, true); });
});

}  // namespace
}  // namespace coamd::bench
