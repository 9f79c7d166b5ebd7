// Elementwise arithmetic at the transformer's token activations (32 or 128 samples x 49 tokens x
// width 1024), against the STREAM ceiling (bytes: every [rows, C] tensor read or written once).
#include "bench_util.h"
#include "ops/elementwise.h"

namespace coamd::bench {
namespace {

// One op over tensors t[0..4] of equal size; `tensors` is how many of them it reads or writes.
struct Elementwise {
  const char* name;
  int tensors;
  void (*run)(const Tensor* t);
};

const Elementwise kOps[] = {
    {"add_forward", 3, [](const Tensor* t) { ops::add_forward(ctx(), t[0], t[1], t[2]); }},
    {"mul_forward", 3, [](const Tensor* t) { ops::mul_forward(ctx(), t[0], t[1], t[2]); }},
    {"mul_backward", 5,
     [](const Tensor* t) { ops::mul_backward(ctx(), t[0], t[1], t[2], t[3], t[4]); }},
    {"scale_forward", 2, [](const Tensor* t) { ops::scale_forward(ctx(), t[0], t[1], 0.5f); }},
    {"axpy", 3, [](const Tensor* t) { ops::axpy(ctx(), t[0], t[1], 0.5f); }},
};

void elementwise(benchmark::State& state, const Elementwise& op, int64_t rows, int64_t cols) {
  const Tensor t[5] = {filled({rows, cols}, "t0", 0.0f), filled({rows, cols}, "t1", 0.25f),
                       filled({rows, cols}, "t2", 0.5f), filled({rows, cols}, "t3", 0.75f),
                       filled({rows, cols}, "t4", 1.0f)};
  run_device(state, [&] { op.run(t); }, 0, op.tensors * 4.0 * rows * cols);
}

const Registrar registrar([] {
  for (const Elementwise& op : kOps)
    for (int64_t rows : {1568, 6272})
      add(op.name, std::to_string(rows) + "x1024", "coamd",
          [&op, rows](benchmark::State& state) { elementwise(state, op, rows, 1024); });
});

}  // namespace
}  // namespace coamd::bench
