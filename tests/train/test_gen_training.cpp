// `coamd train generator` (train/gen_trainer.h) end to end on a small procedural set, over a tiny
// autoencoder and a tiny recognizer made here with random parameters and saved through the
// checkpoint module: the flow loss falls, a resumed run continues bit for bit, the latent and
// caption caches are reused and rebuilt when the autoencoder changes, and bad input is a clear
// error that writes nothing.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numeric>

#include "data/motion_split.h"
#include "data/synth.h"
#include "io/safetensors.h"
#include "expect_error.h"
#include "op_test.h"
#include "random_checkpoints.h"
#include "scratch.h"
#include "synth_fixture.h"
#include "train/ae_checkpoint.h"
#include "train/checkpoint.h"
#include "train/gen_inputs.h"
#include "train/gen_trainer.h"
#include "train/mar_checkpoint.h"

namespace coamd::test {
namespace {

namespace fs = std::filesystem;

const fs::path& scratch() {
  static const ScratchDir dir("gen-training");
  return dir.path();
}

const std::string& synth_dir() {
  // at most 16 tokens: a fast step
  static const std::string dir = write_test_synth(scratch(), 60, 3, 64);
  return dir;
}

// A tiny autoencoder (random parameters of `seed`) and recognizer, as their trainers would save them.
std::string save_autoencoder(const std::string& name, uint64_t seed, const std::string& preset = "tiny") {
  return save_random_autoencoder(synth_dir(), (scratch() / name).string(), seed, preset);
}
std::string save_recognizer(const std::string& name, const std::string& preset = "tiny") {
  return save_random_recognizer(synth_dir(), (scratch() / name).string(), preset);
}

const std::string& tiny_ae() {
  static const std::string path = save_autoencoder("ae.safetensors", 1);
  return path;
}
const std::string& tiny_text() {
  static const std::string path = save_recognizer("mar.safetensors");
  return path;
}

train::GenTrainOptions run(const std::string& name, int steps) {
  train::GenTrainOptions o;
  o.data_dir = synth_dir();
  o.ae = tiny_ae();
  o.text = tiny_text();
  o.preset = "tiny";
  o.steps = steps;
  o.batch = 8;
  o.lr = 1e-3f;
  o.warmup = 10;
  o.schedule = "constant";
  o.ema_decay = 0.99f;
  o.max_grad_norm = 1.0f;
  o.seed = fresh_seed();  // of the generator's init and the run: swept with --gtest_random_seed
  o.out = (scratch() / name / "gen.safetensors").string();
  o.log_csv = (scratch() / name / "log.csv").string();
  o.log_every = 5;
  o.eval_every = 0;
  return o;
}

float mean(const std::vector<float>& v, size_t first, size_t count) {
  return std::accumulate(v.begin() + first, v.begin() + first + count, 0.0f) / count;
}

// The flow loss of the zero-initialised head starts at E|x1 - x0|^2 per channel; 60 steps of the
// tiny generator bring the mean of the last 10 steps below 0.7 of the first 10's (measured: 0.807
// -> 0.048 over 150 steps), the held-out loss on the val split falls too, and the length
// predictor's held-out cross-entropy is below log(17 classes), a uniform guess.
TEST(GenTraining, FlowLossFallsThroughTheCliCodePath) {
  train::GenTrainOptions o = run("falls", 60);
  o.eval_every = 20;
  o.eval_samples = 16;
  const train::GenTrainReport r = train::train_generator(ctx(), o);
  ASSERT_EQ(r.losses.size(), 60u);
  const float first = mean(r.losses, 0, 10), last = mean(r.losses, 50, 10);
  std::printf("generator tiny: flow loss %.3f -> %.3f over 60 steps (%.2f steps/s), held-out %.3f -> %.3f\n", first,
              last, r.steps_per_second, r.evals.front()[0], r.evals.back()[0]);
  EXPECT_LT(last, 0.7f * first);
  EXPECT_EQ(r.eval_split, "val");
  EXPECT_GT(r.eval_entries, 0);
  ASSERT_EQ(r.eval_steps, (std::vector<int64_t>{20, 40, 60}));
  ASSERT_EQ(r.evals.front().size(), 2u);
  EXPECT_LT(r.evals.back()[0], r.evals.front()[0]);
  EXPECT_LT(r.evals.back()[1], std::log(17.0f));
  EXPECT_GT(r.length_parameters, 0);

  const train::GenCheckpoint c = train::read_gen_checkpoint(o.out);
  EXPECT_TRUE(c.has_length_predictor);
  EXPECT_EQ(c.max_tokens, 16);
  EXPECT_EQ(c.length_predictor.classes, 17);
  EXPECT_EQ(c.ae.digest, train::digest_file(tiny_ae()));
  EXPECT_TRUE(train::has_ema(c.file));
  int length_tensors = 0, length_ema = 0;
  for (const auto& [name, tensor] : c.file.tensors()) {
    length_tensors += name.rfind(train::kLengthPrefix, 0) == 0;
    length_ema += name.rfind(std::string(train::kEmaPrefix) + train::kLengthPrefix, 0) == 0;
  }
  EXPECT_GT(length_ema, 0);
  EXPECT_EQ(length_tensors, length_ema + 2);  // the parameters and the optimizer's m and v
  EXPECT_TRUE(c.file.has("length.optim.m") && c.file.has("optim.m"));
  const auto gen = train::load_generator(ctx(), c);
  const auto lengths = train::load_length_predictor(ctx(), c);
  EXPECT_EQ(gen->params().parameter_count(), r.transformer_parameters + r.head_parameters);
  EXPECT_EQ(lengths->params().parameter_count(), r.length_parameters);
  // The log: a header with the held-out columns, filled on evaluation rows only.
  std::ifstream log(o.log_csv);
  std::string header, row;
  std::getline(log, header);
  EXPECT_EQ(header, "step,loss,flow,length,heldout_flow,heldout_length,lr,elapsed_s");
  int rows = 0, evaluated = 0;
  while (std::getline(log, row)) {
    ++rows;
    evaluated += row.find(",,") == std::string::npos;
  }
  EXPECT_EQ(rows, 12);
  EXPECT_EQ(evaluated, 3);
}

// 6 steps and a resume to 12 reproduce 12 uninterrupted steps: losses, held-out losses and the
// final checkpoint (parameters, EMA, both optimizers, host generator) bit for bit.
TEST(GenTraining, ResumedRunIsBitIdentical) {
  train::GenTrainOptions whole = run("whole", 12);
  whole.eval_every = 4;
  whole.eval_samples = 8;
  const train::GenTrainReport w = train::train_generator(ctx(), whole);
  train::GenTrainOptions first = run("split", 6);
  first.seed = whole.seed;
  first.eval_every = 4;
  first.eval_samples = 8;
  const train::GenTrainReport a = train::train_generator(ctx(), first);
  train::GenTrainOptions second = first;
  second.steps = 12;
  second.seed = whole.seed + 1;  // the checkpoint's seed wins
  second.resume = first.out;
  const train::GenTrainReport b = train::train_generator(ctx(), second);
  EXPECT_TRUE(b.latents_cached && b.text_cached);
  ASSERT_EQ(a.losses.size() + b.losses.size(), w.losses.size());
  for (size_t i = 0; i < w.losses.size(); ++i) {
    const float got = i < a.losses.size() ? a.losses[i] : b.losses[i - a.losses.size()];
    EXPECT_EQ(0, std::memcmp(&got, &w.losses[i], sizeof got)) << "step " << i << ": " << got << " vs " << w.losses[i];
  }
  ASSERT_EQ(b.eval_steps, (std::vector<int64_t>{8, 12}));
  EXPECT_EQ(b.evals.back(), w.evals.back());
  const io::Safetensors x = io::read_safetensors(whole.out), y = io::read_safetensors(second.out);
  ASSERT_EQ(x.tensors().size(), y.tensors().size());
  for (const auto& [name, t] : x.tensors()) EXPECT_EQ(t.f32, y.tensor(name).f32) << name;
  for (const char* key : {"train.step", "train.rng", "config", "length_predictor", "max_tokens"})
    EXPECT_EQ(x.meta(key), y.meta(key)) << key;
}

// The caches: a second run reads both; another autoencoder makes new latents (the old file is
// replaced) but keeps the caption embeddings; the cached latents equal a fresh encoding.
TEST(GenTraining, LatentCacheIsReusedAndRebuiltWhenTheAutoencoderChanges) {
  train::GenTrainOptions o = run("cache", 1);
  const train::GenTrainReport fresh = train::train_generator(ctx(), o);
  EXPECT_FALSE(fresh.latents_cached);
  EXPECT_FALSE(fresh.text_cached);
  const train::GenTrainReport again = train::train_generator(ctx(), o);
  EXPECT_TRUE(again.latents_cached);
  EXPECT_TRUE(again.text_cached);
  EXPECT_EQ(fresh.losses, again.losses);

  o.ae = save_autoencoder("other-ae.safetensors", 2);
  const train::GenTrainReport other = train::train_generator(ctx(), o);
  EXPECT_FALSE(other.latents_cached);
  EXPECT_TRUE(other.text_cached);
  EXPECT_NE(fresh.losses, other.losses);
  int latent_files = 0;
  for (const auto& item : fs::directory_iterator(o.out + ".cache"))
    latent_files += item.path().filename().string().rfind("latents-train-", 0) == 0;
  EXPECT_EQ(latent_files, 1);

  // What the cache holds is each entry encoded alone at its own length.
  const data::Dataset d = data::load_motion_split(synth_dir(), "train", 0);
  const train::AeCheckpoint ae = train::read_ae_checkpoint(o.ae);
  bool cached = false;
  const train::EntryLatents latents = train::entry_latents(ctx(), ae, train::digest_file(o.ae), d, o.max_frames, 32,
                                                           o.out + ".cache", "latents-train", &cached);
  EXPECT_TRUE(cached);
  const auto model = train::load_autoencoder(ctx(), ae);
  const int e = 3, frames = 4 * latents.tokens[e];
  ASSERT_GT(frames, 0);
  std::vector<float> x(d.clips[d.entries[e].clip].at(d.entries[e].start, 0),
                       d.clips[d.entries[e].clip].at(d.entries[e].start, 0) + size_t(frames) * 66);
  data::normalize(ae.stats, x.data(), frames);
  const Tensor input = make_tensor(ctx(), {1, frames, 66}, "test motion");
  upload(ctx(), input, x);
  const std::vector<float> z = download(ctx(), model->encode_forward(input, {frames}, false, 0));
  // Bit equality is not promised across batch sizes (the GEMMs may tile differently).
  float scale = 0, diff = 0;
  for (size_t i = 0; i < z.size(); ++i) {
    scale = std::max(scale, std::fabs(z[i]));
    diff = std::max(diff, std::fabs(latents.row(e, 0)[i] - z[i]));
  }
  EXPECT_GT(scale, 0.0f);
  EXPECT_LE(diff, 1e-5f * scale);
}

// Bad input: a clear error naming the file, and no checkpoint, log or cache written.
TEST(GenTraining, BadInputIsAClearErrorThatWritesNothing) {
  auto expect_nothing_written = [](const train::GenTrainOptions& o) {
    EXPECT_FALSE(fs::exists(o.out));
    EXPECT_FALSE(fs::exists(o.log_csv));
    EXPECT_FALSE(fs::exists(o.out + ".cache"));
  };
  train::GenTrainOptions o = run("bad-ae", 2);
  o.ae = (scratch() / "missing-ae.safetensors").string();
  expect_error([&] { train::train_generator(ctx(), o); }, Status::io_error, {"missing-ae.safetensors"});
  expect_nothing_written(o);

  o = run("bad-latent", 2);
  o.ae = save_autoencoder("small-ae.safetensors", 1, "small");
  expect_error([&] { train::train_generator(ctx(), o); }, Status::invalid_argument,
               {"small-ae.safetensors", "256 latent channels", "takes 64"});
  expect_nothing_written(o);

  o = run("bad-text", 2);
  o.text = save_recognizer("small-mar.safetensors", "small");
  expect_error([&] { train::train_generator(ctx(), o); }, Status::invalid_argument,
               {"small-mar.safetensors", "256-wide", "takes 64"});
  expect_nothing_written(o);

  o = run("swapped", 2);
  o.text = tiny_ae();  // an autoencoder where the recognizer belongs
  expect_error([&] { train::train_generator(ctx(), o); }, Status::format_error, {"ae.safetensors", "recognizer"});
  expect_nothing_written(o);
}

}  // namespace
}  // namespace coamd::test
