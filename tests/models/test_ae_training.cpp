#include <cstring>
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numeric>

#include "data/synth.h"
#include "eval/ae_eval.h"
#include "expect_error.h"
#include "io/safetensors.h"
#include "op_test.h"
#include "scratch.h"
#include "synth_fixture.h"
#include "train/ae_trainer.h"

namespace coamd::test {
namespace {

namespace fs = std::filesystem;

// The dataset, checkpoints and logs, removed when the test program ends.
const fs::path& scratch() {
  static const ScratchDir dir("ae-training");
  return dir.path();
}

// The procedural HumanML3D-layout dataset (coamd synth), written once per process.
const std::string& synth_dir() {
  static const std::string dir = write_test_synth(scratch(), 160, 3);
  return dir;
}

train::AeTrainOptions small_run(const std::string& name, int steps) {
  train::AeTrainOptions o;
  o.data_dir = synth_dir();
  o.preset = "tiny";
  o.steps = steps;
  o.batch = 4;
  o.window = 32;
  o.warmup = 3;
  o.lr = 1e-3f;
  o.max_grad_norm = 1.0f;  // every optional part of the step is exercised
  o.ema_decay = 0.9f;
  o.seed = 11;
  o.out = (scratch() / (name + ".safetensors")).string();
  o.log_csv = (scratch() / (name + ".csv")).string();
  o.log_every = 1;
  return o;
}

TEST(AeTraining, ResumedRunReproducesTheUninterruptedLossCurveBitForBit) {
  const train::AeTrainReport whole = train::train_autoencoder(ctx(), small_run("whole", 10));
  train::AeTrainOptions first = small_run("split", 5);
  const train::AeTrainReport a = train::train_autoencoder(ctx(), first);
  train::AeTrainOptions second = small_run("split", 10);
  second.resume = first.out;
  const train::AeTrainReport b = train::train_autoencoder(ctx(), second);
  ASSERT_EQ(whole.losses.size(), 10u);
  ASSERT_EQ(a.losses.size(), 5u);
  ASSERT_EQ(b.losses.size(), 5u);
  EXPECT_EQ(b.first_step, 5);
  for (int i = 0; i < 10; ++i) {
    const float got = i < 5 ? a.losses[i] : b.losses[i - 5];
    EXPECT_EQ(0, std::memcmp(&got, &whole.losses[i], 4)) << "step " << i << ": " << got << " vs " << whole.losses[i];
  }
  // The final checkpoints agree in every tensor, optimizer state and EMA included.
  const io::Safetensors x = io::read_safetensors(small_run("whole", 10).out);
  const io::Safetensors y = io::read_safetensors(second.out);
  ASSERT_EQ(x.tensors().size(), y.tensors().size());
  for (const auto& [name, t] : x.tensors()) EXPECT_EQ(t.f32, y.tensor(name).f32) << name;
  EXPECT_EQ(x.meta("train.step"), "10");
  EXPECT_EQ(x.meta("train.rng"), y.meta("train.rng"));
  EXPECT_TRUE(x.has("optim.m") && x.has("ema.dec.out.weight"));
  // The resumed log continues the first one: a header and ten rows.
  std::ifstream csv(second.log_csv);
  const int lines = static_cast<int>(std::count(std::istreambuf_iterator<char>(csv), {}, '\n'));
  EXPECT_EQ(lines, 11);
}

TEST(AeTraining, CheckpointErrorsNameTheFile) {
  const std::string bogus = (scratch() / "bogus.safetensors").string();
  io::Safetensors f;
  f.metadata["format"] = "something-else";
  io::write_safetensors(bogus, f);
  try {
    train::read_ae_checkpoint(bogus);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::format_error);
    EXPECT_NE(std::string(e.what()).find(bogus), std::string::npos) << e.what();
  }
}

// --width and --latent override the preset's sizes; the checkpoint records them, and a resumed run
// keeps the checkpoint's sizes whatever the options say.
TEST(AeTraining, WidthAndLatentOverrideThePreset) {
  train::AeTrainOptions o = small_run("sized", 2);
  o.width = 48;
  o.latent = 16;
  train::train_autoencoder(ctx(), o);
  const train::AeCheckpoint c = train::read_ae_checkpoint(o.out);
  EXPECT_EQ(c.config.width, 48);
  EXPECT_EQ(c.config.latent, 16);
  EXPECT_EQ(c.file.tensor("dec.in.weight").shape, (Shape{48, 3, 16}));  // [C_out, K, C_in]

  train::AeTrainOptions more = small_run("sized", 3);
  more.resume = o.out;
  train::train_autoencoder(ctx(), more);
  EXPECT_EQ(train::read_ae_checkpoint(more.out).config.latent, 16);

  train::AeTrainOptions bad = small_run("bad-width", 2);
  bad.width = -1;
  expect_error([&] { train::train_autoencoder(ctx(), bad); }, Status::invalid_argument, {"--width"});
}

// Training `tiny` with the default (L1) loss for several hundred steps: the loss must fall by half
// and the test-split MPJPE must beat predicting the training mean pose at every frame by a wide
// margin. (Halving an L1 loss asks more than halving SmoothL1, which is quadratic near zero.)
TEST(AeTraining, TinyLearnsTheProceduralDataset) {
  const size_t steps = 800;
  train::AeTrainOptions o = small_run("tiny", steps);
  o.milestones = {static_cast<int>(steps * 7 / 10)};  // the reference recipe's step decay
  o.gamma = 0.1f;
  o.batch = 16;
  o.warmup = 20;
  o.max_grad_norm = 0.0f;
  o.ema_decay = 0.0f;
  o.log_every = 50;
  const train::AeTrainReport r = train::train_autoencoder(ctx(), o);
  ASSERT_EQ(r.losses.size(), steps);
  const auto mean = [&](size_t from, size_t to) {
    return std::accumulate(r.losses.begin() + from, r.losses.begin() + to, 0.0) / double(to - from);
  };
  const double first = mean(0, steps / 10), last = mean(steps * 8 / 10, steps);
  std::printf("tiny: %.2f steps/s (batch 16, window 32); loss first 10%% %.4f, last 20%% %.4f\n",
              r.steps_per_second, first, last);
  EXPECT_LT(last, 0.5 * first);

  eval::AeEvalOptions e;
  e.data_dir = synth_dir();
  e.checkpoint = o.out;
  const eval::AeEvalReport report = eval::evaluate_autoencoder(ctx(), e);
  std::printf("tiny: test MPJPE %.1f mm vs mean pose %.1f mm; last 4 frames %.1f mm alone, %.1f mm padded\n",
              report.mpjpe_mm, report.mean_pose_mpjpe_mm, report.last4_alone_mm, report.last4_padded_mm);
  EXPECT_GT(report.clips, 10);
  EXPECT_EQ(report.per_joint_mm.size(), 22u);
  EXPECT_LT(report.mpjpe_mm, 0.5 * report.mean_pose_mpjpe_mm);
  EXPECT_GT(report.padded_clips, 0);
}

}  // namespace
}  // namespace coamd::test
