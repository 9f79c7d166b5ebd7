// End-to-end steps at the shapes of benchmarks/peer/pytorch_peer.py: one autoencoder training
// step (zero grads, forward with the three-stream loss, backward, AdamW) for the tiny / small /
// paper presets (window 64), one DiT adaLN block forward + backward (B = 32, L = 49, random
// key-padding lengths) at widths 128 / 384 / 1024, one generator training step (transformer +
// flow head, B = 32 / 32 / 8, 49 tokens, multiplier 4), the recognizer's training step (both
// losses, backward, AdamW; batch 32, 196 frames) per preset and one guidance evaluation (S and
// dS/dx, paper preset) at batch 1 and 32, and whole generations of 196-frame motions (guided and
// unguided, batch 1 and 32, per preset; the peer's "generate" entry runs the same loop; its "mar"
// and "mar_guidance" entries the recognizer's two). Wall-clock time per step, each step ending with
// a queue finish, as the peer sees it. Counters: OpenCL launches per step, the GEMMs' GFLOP per
// step (gemm_gflop) and their rate over the wall time (gemm_gflops); e2e_launch times launches
// alone. With COAMD_PROFILE=1 the label lists the kernels taking the most device time.
// scripts/bench_e2e.sh puts the results beside the peer's. A later network (flow head, recognizer, generator step) is one more step
// function registered as e2e_<stage>/<preset>/coamd through add_e2e and timed by run_steps, the
// same path, with the peer's matching entry in pytorch_peer.py's NETWORKS.
#include <algorithm>
#include <chrono>
#include <functional>
#include <map>
#include <random>
#include <sstream>

#include "bench_util.h"
#include "generate/generate.h"
#include "models/autoencoder.h"
#include "models/recognizer.h"
#include "models/generator.h"
#include "models/transformer_block.h"
#include "ops/elementwise.h"
#include "train/optimizer.h"

namespace coamd::bench {
namespace {

// Without profiling events unless COAMD_PROFILE=1: the timed steps are the library as used.
Context& e2e_ctx() {
  static Context context;
  return context;
}

std::vector<float> random_host(size_t n, float bound, uint64_t seed) {
  std::mt19937 rng(static_cast<unsigned>(seed));
  std::uniform_real_distribution<float> dist(-bound, bound);
  std::vector<float> host(n);
  for (float& v : host) v = dist(rng);
  return host;
}

Tensor uploaded(Context& c, const Shape& shape, const std::string& name, uint64_t seed) {
  Tensor t = make_tensor(c, shape, name);
  upload(c, t, random_host(static_cast<size_t>(shape_numel(shape)), 1.0f, seed));
  return t;
}

// "kernels 120.3 ms/step: name 41%, name 22%, ..." (the five with the most device time); the
// difference to the wall time is launch overhead and idle device.
std::string top_kernels(const std::vector<KernelTiming>& timings, double steps) {
  std::map<std::string, double> by_name;
  double total = 0;
  for (const KernelTiming& t : timings) {
    by_name[t.name] += t.milliseconds;
    total += t.milliseconds;
  }
  std::vector<std::pair<double, std::string>> sorted;
  for (const auto& [name, ms] : by_name) sorted.emplace_back(ms, name);
  std::sort(sorted.rbegin(), sorted.rend());
  std::ostringstream out;
  out.precision(1);
  out << "kernels " << std::fixed << total / steps << " ms/step: ";
  for (size_t i = 0; i < std::min<size_t>(5, sorted.size()); ++i)
    out << (i ? ", " : "") << sorted[i].second << " " << int(100 * sorted[i].first / total + 0.5)
        << "%";
  return out.str();
}

// Warm-up steps (kernel builds, page faults), then wall time per step including a finish.
void run_steps(benchmark::State& state, const std::function<void()>& step, int warmups = 2) {
  Context& c = e2e_ctx();
  for (int i = 0; i < warmups; ++i) step();
  c.finish();
  if (c.profiling()) c.take_timings();
  const uint64_t launches0 = c.launch_count(), flops0 = c.gemm_flop_count();
  double seconds = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    step();
    c.finish();
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(elapsed);
    seconds += elapsed;
  }
  const double iterations = static_cast<double>(state.iterations());
  const double flops = double(c.gemm_flop_count() - flops0);
  state.counters["launches"] = double(c.launch_count() - launches0) / iterations;
  state.counters["gemm_gflop"] = flops / iterations * 1e-9;
  state.counters["gemm_gflops"] = seconds > 0 ? flops / seconds * 1e-9 : 0.0;
  if (c.profiling()) state.SetLabel(top_kernels(c.take_timings(), iterations));
}

void ae_step(benchmark::State& state, const std::string& preset, int batch) {
  Context& c = e2e_ctx();
  const int window = 64;
  const models::AeConfig config = models::AeConfig::preset(preset);
  models::Autoencoder ae(c, config, 0);
  train::AdamW opt(c, ae.params(), train::AdamWConfig{});  // betas 0.9 / 0.99, no decay, as the peer
  const Tensor x = uploaded(c, {batch, window, config.dims()}, "x", 1);
  const std::vector<int> lengths(batch, window);
  uint64_t seed = 0;
  run_steps(state, [&] {
    ae.params().zero_grads(c);
    ae.forward_enqueue(x, lengths, true, ++seed);  // as the trainer: no loss read inside the step
    ae.backward();
    opt.step(c, 2e-4f);
  });
  state.counters["params"] = double(ae.params().parameter_count());
}

void block_step(benchmark::State& state, int width, int heads) {
  Context& c = e2e_ctx();
  const int B = 32, L = 49;
  const models::TransformerBlockConfig config{width, heads, 4 * width};
  ParamStore store;
  models::transformer_block_declare(store, "block.", config);
  store.allocate(c);
  upload(c, store.flat_params(), random_host(store.size(), 0.02f, 2));
  const auto params = models::transformer_block_params(store, "block.", false);
  const auto grads = models::transformer_block_params(store, "block.", true);
  Arena arena(c,
              models::transformer_block_acts_size(config, B, L) +
                  models::transformer_block_scratch_size(config, B, L),
              "bench block");
  const auto acts = models::transformer_block_acts(arena, config, B, L);
  const auto scratch = models::transformer_block_scratch(arena, config, B, L);
  const Tensor x = uploaded(c, {B, L, width}, "x", 3), cond = uploaded(c, {B, width}, "c", 4);
  const Tensor d_y = uploaded(c, {B, L, width}, "d_y", 5);
  const Tensor d_x = make_tensor(c, {B, L, width}, "d_x"), d_c = make_tensor(c, {B, width}, "d_c");
  std::mt19937 rng(6);
  std::vector<int32_t> host_lengths(B);
  for (int32_t& l : host_lengths) l = std::uniform_int_distribution<int>(10, L)(rng);
  const Tensor lengths = make_tensor(c, {B}, "lengths", DType::i32);
  upload(c, lengths, host_lengths);
  run_steps(state, [&] {
    store.zero_grads(c);
    models::transformer_block_forward(c, config, acts, params, x, cond, lengths, 0);
    models::transformer_block_backward(c, config, d_x, d_c, grads, scratch, d_y, acts, params, x,
                                       cond, lengths, 0);
  });
}

// The recognizer's shapes: batch 32 (the released training), clips padded to 196 frames with
// lengths 40..196, one caption each of 6..14 words (padded to max_tokens), ten class texts.
struct MarInputs {
  models::MarBatch batch;
  std::vector<std::string> classes;
};

MarInputs mar_inputs(models::Recognizer& mar, int batch, uint64_t seed) {
  Context& c = e2e_ctx();
  const int frames = 196;
  std::mt19937 rng(static_cast<unsigned>(seed));
  MarInputs in;
  in.batch.motion = uploaded(c, {batch, frames, mar.config().dims()}, "motion", seed);
  for (int i = 0; i < batch; ++i) {
    in.batch.lengths.push_back(std::uniform_int_distribution<int>(40, frames)(rng));
    std::string caption;
    const int words = std::uniform_int_distribution<int>(6, 14)(rng);
    for (int w = 0; w < words; ++w)
      caption += mar.vocabulary().word(std::uniform_int_distribution<int>(2, mar.vocabulary().size() - 1)(rng)) + " ";
    in.batch.captions.push_back(mar.encode_words(caption));
    in.batch.target_class.push_back(i % 10);
    in.batch.classes.push_back({i % 10});
  }
  for (int k = 0; k < 10; ++k) in.classes.push_back(mar.vocabulary().word(2 + k));
  return in;
}

text::Vocabulary mar_vocabulary() {
  return text::Vocabulary::build({"a person walks forward slowly then turns around and jumps",
                                  "someone waves the left hand while kicking with the right leg"},
                                 nullptr);
}

void mar_step(benchmark::State& state, const std::string& preset) {
  Context& c = e2e_ctx();
  models::Recognizer mar(c, models::MarConfig::preset(preset), mar_vocabulary(), 0);
  train::AdamW opt(c, mar.params(), train::AdamWConfig{});
  const MarInputs in = mar_inputs(mar, 32, 1);
  mar.set_class_texts(in.classes);
  uint64_t seed = 0;
  run_steps(state, [&] {
    mar.params().zero_grads(c);
    mar.forward_enqueue(in.batch, true, ++seed);
    mar.backward();
    opt.step(c, 1e-4f);
  });
  state.counters["params"] = double(mar.params().parameter_count());
}

// One guidance evaluation (paper preset): S and dS/dx for `batch` motions of 196 frames.
void mar_guidance(benchmark::State& state, int batch) {
  Context& c = e2e_ctx();
  models::Recognizer mar(c, models::MarConfig::preset("paper"), mar_vocabulary(), 0);
  const MarInputs in = mar_inputs(mar, batch, 2);
  const Tensor text = uploaded(c, {batch, mar.config().embed}, "text", 3);
  const Tensor d_x = make_tensor(c, in.batch.motion.shape, "d_x");
  run_steps(state, [&] {
    mar.guidance(in.batch.motion, in.batch.lengths, text, models::GuidanceWeights{}, d_x);
  });
  state.counters["params"] = double(mar.params().parameter_count());
}

// One generator training step (zero grads, masking + transformer + flow head + loss, backward,
// AdamW) on B clips of 49 tokens with random lengths, multiplier 4: the peer's shapes.
void generator_step(benchmark::State& state, const std::string& preset, int batch) {
  Context& c = e2e_ctx();
  const int L = 49;
  const models::GeneratorConfig config = models::GeneratorConfig::preset(preset);
  models::Generator gen(c, config, 0);
  train::AdamW opt(c, gen.params(), train::AdamWConfig{0.9f, 0.99f, 1e-8f, 1e-5f, 0.0f});
  models::GeneratorBatch b;
  b.batch = batch;
  b.length = L;
  b.latents = random_host(size_t(batch) * L * config.transformer.channels, 1.0f, 7);
  b.text = random_host(size_t(batch) * config.transformer.condition, 1.0f, 8);
  std::mt19937 rng(9);
  for (int i = 0; i < batch; ++i) b.lengths.push_back(std::uniform_int_distribution<int>(10, L)(rng));
  uint64_t seed = 0;
  run_steps(state, [&] {
    gen.params().zero_grads(c);
    gen.forward(b, ++seed);
    gen.backward();
    opt.step(c, 2e-4f);
  });
  state.counters["params"] = double(gen.params().parameter_count());
}

// One guided or unguided generation of `batch` 196-frame motions (49 tokens, K = 12, Euler with 32
// steps, CFG 4.5: the peer's loop, and the same number of head evaluations as the default Heun 16)
// with random networks of one preset; the counter launches_per_step is per masked-generation step.
void generation(benchmark::State& state, const std::string& preset, int batch, bool guided) {
  Context& c = e2e_ctx();
  models::Autoencoder ae(c, models::AeConfig::preset(preset), 1);
  models::Recognizer mar(c, models::MarConfig::preset(preset), mar_vocabulary(), 2);
  models::Generator gen(c, models::GeneratorConfig::preset(preset), 3);
  data::NormStats stats;
  stats.mean.assign(66, 0.0f);
  stats.std.assign(66, 1.0f);
  generate::GenerateOptions options;
  options.flow = {32, models::OdeSolver::euler, 4.5f};
  options.guidance = guided;
  const std::vector<generate::Request> requests(batch, generate::Request{"a person walks forward", 49, {}, {}});
  // One warm-up: a generation runs every kernel and arena size of the next. None at `paper` batch
  // 32, as the peer at every batch > 1: there a generation takes some twenty minutes here, its
  // one-off costs (arena growth, packing each weight once) well under a second.
  const int warmups = preset == "paper" && batch > 1 ? 0 : 1;
  run_steps(state, [&] { generate::generate(c, {ae, stats, mar, stats, gen}, requests, options); },
            warmups);
  state.counters["launches_per_step"] = state.counters["launches"] / options.steps;
}

// What one launch costs with nothing to compute: 1,000 launches of a one-element axpy and a
// finish, in the context generation runs in. With the launches of a generation it bounds how fast
// a launch-bound generation can be (scripts/bench_e2e.sh's generation table).
void launch_cost(benchmark::State& state) {
  Context& c = e2e_ctx();
  const Tensor x = uploaded(c, {1}, "x", 1), y = uploaded(c, {1}, "y", 2);
  run_steps(state, [&] {
    for (int i = 0; i < 1000; ++i) ops::axpy(c, y, x, 1e-6f);
  });
}

void add_e2e(const std::string& name, int iterations, std::function<void(benchmark::State&)> body) {
  auto* b = benchmark::RegisterBenchmark(name.c_str(), [body](benchmark::State& state) {
    try {
      body(state);
    } catch (const std::exception& e) {
      state.SkipWithError(e.what());
    }
  });
  b->UseManualTime()->Unit(benchmark::kMillisecond);
  if (iterations > 0)
    b->Iterations(iterations);
  else
    b->MinTime(2.0);
}

const Registrar registrar([] {
  const struct {
    const char* preset;
    int batch, iterations;  // 0: as many as fit the minimum time
  } ae[] = {{"tiny", 64, 0}, {"small", 64, 10}, {"paper", 16, 3}};
  for (const auto& p : ae)
    add_e2e(std::string("e2e_ae_train_step/") + p.preset + "/coamd", p.iterations,
            [p](benchmark::State& state) { ae_step(state, p.preset, p.batch); });
  const struct {
    const char* preset;
    int width, heads, iterations;
  } blocks[] = {{"tiny", 128, 4, 0}, {"small", 384, 6, 0}, {"paper", 1024, 16, 5}};
  for (const auto& p : blocks)
    add_e2e(std::string("e2e_transformer_block/") + p.preset + "/coamd", p.iterations,
            [p](benchmark::State& state) { block_step(state, p.width, p.heads); });
  const struct {
    const char* preset;
    int iterations;
  } mar[] = {{"tiny", 0}, {"small", 3}, {"paper", 1}};
  for (const auto& p : mar)
    add_e2e(std::string("e2e_mar_train_step/") + p.preset + "/coamd", p.iterations,
            [p](benchmark::State& state) { mar_step(state, p.preset); });
  for (const int batch : {1, 32})
    add_e2e("e2e_mar_guidance/b" + std::to_string(batch) + "/coamd", batch == 1 ? 0 : 2,
            [batch](benchmark::State& state) { mar_guidance(state, batch); });
  const struct {
    const char* preset;
    int batch, iterations;
  } generators[] = {{"tiny", 32, 0}, {"small", 32, 5}, {"paper", 8, 2}};
  for (const auto& p : generators)
    add_e2e(std::string("e2e_generator_train_step/") + p.preset + "/coamd", p.iterations,
            [p](benchmark::State& state) { generator_step(state, p.preset, p.batch); });
  add_e2e("e2e_launch/axpy_1/coamd", 0, launch_cost);
  for (const char* preset : {"tiny", "small", "paper"})
    for (const int batch : {1, 32})
      for (const bool guided : {false, true})
        add_e2e(std::string(guided ? "e2e_generate_guided/" : "e2e_generate/") + preset + "_b" + std::to_string(batch) +
                    "/coamd",
                1, [=](benchmark::State& state) { generation(state, preset, batch, guided); });
});

}  // namespace
}  // namespace coamd::bench
