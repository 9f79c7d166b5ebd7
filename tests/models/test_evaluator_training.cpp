// `coamd train evaluator` on a tiny procedural set: the first step's loss against the double
// reference of the evaluator and of the contrastive loss on the same batch, a few steps lower the
// loss, resume is exact, the seed fixes the run, and bad input is a clear error that writes nothing.
#include <cstring>
#include <filesystem>
#include <numeric>

#include "data/batching.h"
#include "data/motion_split.h"
#include "data/synth.h"
#include "io/safetensors.h"
#include "model_test.h"
#include "op_test.h"
#include "ref/contrastive_loss.h"
#include "ref/evaluator.h"
#include "scratch.h"
#include "synth_fixture.h"
#include "train/evaluator_trainer.h"

namespace coamd::test {
namespace {

namespace fs = std::filesystem;

const fs::path& scratch() {
  static const ScratchDir dir("evaluator-training");
  return dir.path();
}

const std::string& synth_dir() {
  static const std::string dir = write_test_synth(scratch(), 40, 3, 48);
  return dir;
}

train::EvaluatorTrainOptions tiny_run(const std::string& name, int steps) {
  train::EvaluatorTrainOptions o;
  o.data_dir = synth_dir();
  o.preset = "tiny";
  o.steps = steps;
  o.batch = 8;
  o.max_frames = 48;
  o.lr = 1e-3f;
  o.dropout = 0.0f;
  o.out = (scratch() / (name + ".safetensors")).string();
  o.log_every = 0;
  return o;
}

double mean(const std::vector<float>& v, size_t begin, size_t end) {
  return std::accumulate(v.begin() + long(begin), v.begin() + long(end), 0.0) / double(end - begin);
}

// The loss of step 0 from the initial parameters (the seed's), recomputed in double: the sampler's
// batch 0, its captions' features, the shift of step 0, both towers and the loss by reference.
TEST(EvaluatorTraining, FirstLossMatchesDoubleReference) {
  const train::EvaluatorTrainOptions o = tiny_run("reference", 1);
  const train::EvaluatorTrainReport r = train::train_evaluator(ctx(), o);
  ASSERT_EQ(r.losses.size(), 1u);

  const models::EvaluatorConfig c = [&] {
    models::EvaluatorConfig t = models::EvaluatorConfig::preset("tiny");
    t.dropout = 0.0f;
    return t;
  }();
  const models::Evaluator initial(ctx(), c, o.seed);
  const ref::ParamMap params = unpack_params(initial.params(), to_doubles(download(ctx(), initial.params().flat_params())));
  const data::Dataset dataset = data::load_motion_split(o.data_dir, "train", 0);
  const data::NormStats stats = data::dataset_stats(dataset);
  data::BatchOptions bo;
  bo.batch_size = o.batch, bo.window = o.max_frames, bo.unit = 4, bo.seed = o.seed, bo.stats = &stats;
  const data::Batch b = data::BatchSampler(dataset, bo).batch_at(0);
  std::vector<const data::Caption*> captions;
  for (int i = 0; i < b.batch; ++i)
    for (const data::Caption& cap : dataset.entries[b.entries[i]].captions)
      if (cap.text == b.captions[i]) {
        captions.push_back(&cap);
        break;
      }
  ASSERT_EQ(captions.size(), size_t(o.batch));
  const text::CaptionFeatures f = text::caption_features(text::WordVectors(c.word), captions);
  const auto as_rows = [](const std::vector<float>& v, int64_t cols) {
    return ref::Mat(Eigen::Map<const Eigen::MatrixXf>(v.data(), cols, int64_t(v.size()) / cols).transpose().cast<double>());
  };
  const ref::Mat text = ref::evaluator_text(c, params, as_rows(f.words, c.word), as_rows(f.pos, c.pos), f.lengths);
  const ref::Mat motion = ref::evaluator_motion(c, params, as_rows(b.motion, c.motion_dim), b.frames, b.lengths, true, 0);
  const int shift = train::mismatch_shift(o.seed, 0, o.batch);
  const ref::ContrastiveLoss want = ref::contrastive_loss_forward(text, motion, shift, o.margin);
  EXPECT_GT(want.mismatched, 0.0);  // both terms take part
  EXPECT_NEAR(r.losses[0], want.matched + want.mismatched, 1e-4 * (want.matched + want.mismatched));
}

TEST(EvaluatorTraining, AFewStepsLowerTheLoss) {
  const train::EvaluatorTrainReport r = train::train_evaluator(ctx(), tiny_run("learns", 80));
  ASSERT_EQ(r.losses.size(), 80u);
  EXPECT_EQ(r.table_words, 0);
  // Batches differ in difficulty: means over 10 steps.
  const double first = mean(r.losses, 0, 10), last = mean(r.losses, 70, 80);
  std::printf("evaluator tiny: loss %.3f over the first 10 steps, %.3f over the last 10\n", first, last);
  EXPECT_LT(last, 0.6 * first);
}

// Resumed from step 3 of 6 (dropout on, an EMA, clipping), the losses and the final checkpoint
// equal the uninterrupted run's bit for bit; the checkpoint's seed is kept.
TEST(EvaluatorTraining, ResumeIsExact) {
  auto run = [&](const std::string& name, int steps) {
    train::EvaluatorTrainOptions o = tiny_run(name, steps);
    o.dropout = 0.2f;
    o.ema_decay = 0.9f;
    o.max_grad_norm = 1.0f;
    return o;
  };
  const train::EvaluatorTrainReport whole = train::train_evaluator(ctx(), run("resume-whole", 6));
  const train::EvaluatorTrainOptions first = run("resume-split", 3);
  const train::EvaluatorTrainReport a = train::train_evaluator(ctx(), first);
  train::EvaluatorTrainOptions second = run("resume-split", 6);
  second.resume = first.out;
  second.seed = 99;
  const train::EvaluatorTrainReport b = train::train_evaluator(ctx(), second);
  ASSERT_EQ(a.losses.size() + b.losses.size(), 6u);
  for (size_t i = 0; i < 6; ++i) {
    const float got = i < 3 ? a.losses[i] : b.losses[i - 3];
    EXPECT_EQ(0, std::memcmp(&got, &whole.losses[i], 4)) << "step " << i << ": " << got << " vs " << whole.losses[i];
  }
  const io::Safetensors x = io::read_safetensors(run("resume-whole", 6).out), y = io::read_safetensors(second.out);
  ASSERT_EQ(x.tensors().size(), y.tensors().size());
  for (const auto& [name, t] : x.tensors()) EXPECT_EQ(t.f32, y.tensor(name).f32) << name;
  const train::EvaluatorCheckpoint ckpt = train::read_evaluator_checkpoint(second.out);
  EXPECT_EQ(ckpt.config.embedding, 64);
  EXPECT_EQ(ckpt.stats.dims(), 66);
  EXPECT_EQ(ckpt.max_frames, 48);  // what evaluation pads to
}

TEST(EvaluatorTraining, TheSeedFixesTheRun) {
  const auto losses = [&](const std::string& name, uint64_t seed) {
    train::EvaluatorTrainOptions o = tiny_run(name, 3);
    o.dropout = 0.2f;
    o.seed = seed;
    return train::train_evaluator(ctx(), o).losses;
  };
  const std::vector<float> a = losses("seed-a", 5), b = losses("seed-b", 5), c = losses("seed-c", 6);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  EXPECT_EQ(io::read_safetensors(tiny_run("seed-a", 3).out).tensor("text.hidden").f32,
            io::read_safetensors(tiny_run("seed-b", 3).out).tensor("text.hidden").f32);
}

TEST(EvaluatorTraining, BadInputIsAClearErrorAndWritesNothing) {
  const auto expect_error = [](const train::EvaluatorTrainOptions& o, Status status, const std::string& word) {
    try {
      train::train_evaluator(ctx(), o);
      ADD_FAILURE() << "expected an error naming '" << word << "'";
    } catch (const Error& e) {
      EXPECT_EQ(e.status(), status) << e.what();
      EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(o.out));
  };
  train::EvaluatorTrainOptions test_split = tiny_run("bad-split", 2);
  test_split.split = "test";
  expect_error(test_split, Status::invalid_argument, "training split only");
  train::EvaluatorTrainOptions glove = tiny_run("bad-glove", 2);
  glove.word_vectors = (scratch() / "no-such-glove.txt").string();
  expect_error(glove, Status::io_error, "no-such-glove.txt");
  train::EvaluatorTrainOptions frames = tiny_run("bad-frames", 2);
  frames.max_frames = 50;
  expect_error(frames, Status::invalid_argument, "multiple of 4");
}

}  // namespace
}  // namespace coamd::test
