// One direction of the T2M evaluator's GRUs, forward and backward, every sample full length:
// the motion encoder's (32 x 49 steps, 1024 -> 1024) and the text encoder's (32 x 22 words,
// 512 -> 512). FLOPs count the GEMMs (forward 2 BT 3H (I + H), backward twice that). The
// "openblas" peer runs only the forward's GEMMs (the input projection and one [B, H] x [H, 3H] per
// step), a lower bound for a GRU built on them.
#include "bench_util.h"
#include "ops/gru.h"

namespace coamd::bench {
namespace {

void gru(benchmark::State& state, int batch, int steps, int input, int hidden, bool backward) {
  const ops::GruShape s{batch, steps, input, hidden, true};
  const Tensor in = filled({batch, steps, input}, "in", 0.25f);
  const Tensor out = filled({batch, steps, hidden}, "out", 0.0f);
  const Tensor final = filled({batch, hidden}, "final", 0.0f);
  const Tensor h0 = filled({batch, hidden}, "h0", 0.1f);
  const Tensor gates = filled({batch, steps, 4 * hidden}, "gates", 0.0f);
  const Tensor ws = filled({int64_t(ops::gru_workspace_size(s))}, "workspace", 0.0f);
  const Tensor lengths = make_tensor(ctx(), {batch}, "lengths", DType::i32);
  upload(ctx(), lengths, std::vector<int32_t>(batch, steps));
  const ops::GruParams p{filled({3 * hidden, input}, "weight_ih", 0.01f),
                         filled({3 * hidden, hidden}, "weight_hh", 0.01f),
                         filled({3 * hidden}, "bias_ih", 0.0f), filled({3 * hidden}, "bias_hh", 0.0f)};
  const double flops = 2.0 * batch * steps * 3 * hidden * (input + hidden);
  if (!backward) {
    run_device(
        state, [&] { ops::gru_forward(ctx(), s, out, final, gates, ws, in, lengths, h0, p); },
        flops, 0);
    return;
  }
  const Tensor d_in = filled(in.shape, "d_in", 0.0f), d_h0 = filled(h0.shape, "d_h0", 0.0f);
  const ops::GruParams d{filled(p.weight_ih.shape, "d_weight_ih", 0.0f),
                         filled(p.weight_hh.shape, "d_weight_hh", 0.0f),
                         filled(p.bias_ih.shape, "d_bias_ih", 0.0f),
                         filled(p.bias_hh.shape, "d_bias_hh", 0.0f)};
  ops::gru_forward(ctx(), s, out, final, gates, ws, in, lengths, h0, p);
  run_device(
      state,
      [&] {
        ops::gru_backward(ctx(), s, d_in, d_h0, d, ws, Tensor(), final, in, lengths, h0, out,
                          gates, p);
      },
      2 * flops, 0);
}

void peer(benchmark::State& state, int batch, int steps, int input, int hidden) {
  PeerGemm projection{dense_gemm(Trans::no, Trans::yes, size_t(batch) * steps, 3 * hidden, input)};
  PeerGemm recurrence{dense_gemm(Trans::no, Trans::yes, batch, 3 * hidden, hidden), 0.0f,
                      size_t(steps)};
  run_openblas(state, {projection, recurrence}, 0);
}

struct Size {
  const char* name;
  int batch, steps, input, hidden;
};

const Registrar registrar([] {
  const Size sizes[] = {{"32x49x1024->1024", 32, 49, 1024, 1024}, {"32x22x512->512", 32, 22, 512, 512}};
  for (const Size& z : sizes) {
    for (bool backward : {false, true})
      add(backward ? "gru_backward" : "gru_forward", z.name, "coamd",
          [z, backward](benchmark::State& state) {
            gru(state, z.batch, z.steps, z.input, z.hidden, backward);
          });
    add("gru_forward", z.name, "openblas", [z](benchmark::State& state) {
      peer(state, z.batch, z.steps, z.input, z.hidden);
    });
  }
});

}  // namespace
}  // namespace coamd::bench
