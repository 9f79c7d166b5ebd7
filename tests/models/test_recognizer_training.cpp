// `coamd train recognizer` end to end on a small procedural set: the loop trains the recognizer
// (both towers), and the trained model recognises held-out clips well above chance; bad input to
// training and to the recognizer's tools is a clear error that writes nothing.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <filesystem>

#include "data/npy.h"
#include "data/synth.h"
#include "eval/recognition.h"
#include "io/safetensors.h"
#include "op_test.h"
#include "scratch.h"
#include "synth_fixture.h"
#include "text/vocabulary.h"
#include "train/mar_trainer.h"

namespace coamd::test {
namespace {

namespace fs = std::filesystem;

const fs::path& scratch() {
  static const ScratchDir dir("recognizer-training");
  return dir.path();
}

const std::string& synth_dir() {
  // short clips keep the test fast
  static const std::string dir = write_test_synth(scratch(), 300, 5, 64);
  return dir;
}

train::MarTrainOptions small_run(const std::string& name, int steps) {
  train::MarTrainOptions o;
  o.data_dir = synth_dir();
  o.preset = "tiny";
  o.steps = steps;
  o.batch = 16;
  o.max_frames = 64;
  o.lr = 5e-4f;
  o.warmup = 20;
  o.dropout = 0.0f;
  o.seed = 2;
  o.out = (scratch() / (name + ".safetensors")).string();
  o.log_every = 0;
  return o;
}

template <class F>
void expect_error(F&& call, Status status, const std::string& word) {
  try {
    call();
    ADD_FAILURE() << "expected an error naming '" << word << "'";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), status) << e.what();
    EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
  }
}

// The margin: top-1 on the held-out test split above chance + 0.4 (chance, a uniform guess over the
// 27 label texts: 0.04; 150 steps reach 0.76 on PoCL), and text-to-motion R@5 among the 45 clips
// of the split above 0.5 (chance 0.11; reached 0.91).
TEST(RecognizerTraining, TinyRecognizerBeatsChanceOnHeldOutClips) {
  const train::MarTrainOptions o = small_run("tiny", 150);
  const train::MarTrainReport r = train::train_recognizer(ctx(), o);
  ASSERT_EQ(r.losses.size(), 150u);
  EXPECT_GT(r.classes, 10);
  EXPECT_EQ(r.labelled, r.entries);
  // The loss is no measure of progress here: the description terms start near 0, as every caption
  // of the untrained text tower is a false negative of every other (similarity > 0.8).
  std::printf("recognizer tiny: %.2f steps/s; last loss %.3f\n", r.steps_per_second, r.losses.back());
  EXPECT_TRUE(std::isfinite(r.losses.back()));

  eval::MarEvalOptions e;
  e.data_dir = synth_dir();
  e.checkpoint = o.out;
  const eval::MarEvalReport report = eval::evaluate_recognizer(ctx(), e);
  std::printf("%s", eval::format_report(report, e.batch).c_str());
  EXPECT_GT(report.clips, 30);
  EXPECT_GT(report.chance_top1, 0.0);
  EXPECT_GT(report.top1_fused, report.chance_top1 + 0.4);
  EXPECT_GT(report.t2m_all[3], 0.5);
  for (size_t k = 1; k < eval::kRecallAt.size(); ++k) EXPECT_GE(report.t2m_all[k], report.t2m_all[k - 1]);
}

// Resuming reproduces the uninterrupted run bit for bit, here with frozen GloVe-initialised word
// vectors (saved beside the trained parameters, never optimised) and an EMA.
TEST(RecognizerTraining, ResumeIsExactWithFrozenWordVectors) {
  const std::string glove = (scratch() / "glove.txt").string();
  {
    std::ofstream g(glove);
    const char* words[] = {"a", "person", "man", "jumps", "walks", "forward", "kicks", "waves", "hand"};
    for (int w = 0; w < 9; ++w) {
      g << words[w];
      for (int d = 0; d < 8; ++d) g << ' ' << std::sin(1.0 + w * 8 + d);
      g << '\n';
    }
  }
  auto run = [&](const std::string& name, int steps) {
    train::MarTrainOptions o = small_run(name, steps);
    o.word_vectors = glove;
    o.freeze_words = true;
    o.ema_decay = 0.9f;
    o.max_grad_norm = 1.0f;
    o.dropout = 0.1f;  // dropout masks come from the step seed
    return o;
  };
  const train::MarTrainReport whole = train::train_recognizer(ctx(), run("resume-whole", 6));
  const train::MarTrainOptions first = run("resume-split", 3);
  const train::MarTrainReport a = train::train_recognizer(ctx(), first);
  train::MarTrainOptions second = run("resume-split", 6);
  second.resume = first.out;
  second.seed = 99;  // the checkpoint's seed is kept
  const train::MarTrainReport b = train::train_recognizer(ctx(), second);
  ASSERT_EQ(whole.losses.size(), 6u);
  ASSERT_EQ(a.losses.size() + b.losses.size(), 6u);
  for (size_t i = 0; i < 6; ++i) {
    const float got = i < 3 ? a.losses[i] : b.losses[i - 3];
    EXPECT_EQ(0, std::memcmp(&got, &whole.losses[i], 4)) << "step " << i << ": " << got << " vs " << whole.losses[i];
  }
  const io::Safetensors x = io::read_safetensors(run("resume-whole", 6).out), y = io::read_safetensors(second.out);
  ASSERT_EQ(x.tensors().size(), y.tensors().size());
  for (const auto& [name, t] : x.tensors()) EXPECT_EQ(t.f32, y.tensor(name).f32) << name;
  ASSERT_TRUE(x.has("text.words"));
  EXPECT_FALSE(x.has("ema.text.words")) << "the frozen table is not optimised";
  const train::MarCheckpoint c = train::read_mar_checkpoint(second.out);
  EXPECT_TRUE(c.config.freeze_words);
  EXPECT_EQ(c.config.word_dim, 8);
  const std::vector<float>& table = x.f32("text.words");  // a GloVe word keeps its vector
  const int32_t jumps = c.vocabulary.id("jumps");
  ASSERT_NE(jumps, text::Vocabulary::kUnk);
  for (int d = 0; d < 8; ++d) EXPECT_NEAR(table[size_t(jumps) * 8 + d], std::sin(1.0 + 3 * 8 + d), 1e-5);  // 6 digits
}

TEST(RecognizerTraining, BadInputIsAClearErrorAndWritesNothing) {
  train::MarTrainOptions o = small_run("bad", 2);
  o.labels = (scratch() / "no-such-labels.json").string();
  expect_error([&] { train::train_recognizer(ctx(), o); }, Status::io_error, "no-such-labels.json");
  EXPECT_FALSE(fs::exists(o.out));
  expect_error([] { eval::read_label_file("/nonexistent/labels.txt"); }, Status::io_error, "/nonexistent/labels.txt");
  train::MarTrainOptions styles = small_run("styles", 2);
  styles.held_out_styles = {"elderly"};  // a HumanML3D-layout set has no styles
  expect_error([&] { train::train_recognizer(ctx(), styles); }, Status::invalid_argument, "no Bandai-2 directory");
  EXPECT_FALSE(fs::exists(styles.out));

  // Motion files: NaN, the wrong joint count, too few or too many frames.
  std::vector<float> poses(10 * 22 * 3, 0.1f);
  const std::string good = (scratch() / "good.npy").string();
  data::write_npy(good, poses.data(), {10, 22, 3});
  EXPECT_EQ(eval::read_motion_file(good, 22, 64).frames, 10);
  poses[5 * 66 + 7] = std::nanf("");
  const std::string nan = (scratch() / "nan.npy").string();
  data::write_npy(nan, poses.data(), {10, 22, 3});
  expect_error([&] { eval::read_motion_file(nan, 22, 64); }, Status::invalid_argument, "frame 5, joint 2");
  const std::string joints = (scratch() / "joints.npy").string();
  data::write_npy(joints, poses.data(), {10, 21, 3});
  expect_error([&] { eval::read_motion_file(joints, 22, 64); }, Status::invalid_argument, "joints.npy");
  expect_error([&] { eval::read_motion_file(good, 22, 8); }, Status::invalid_argument, "10 frames");
  const std::string one = (scratch() / "one.npy").string();
  data::write_npy(one, poses.data(), {1, 66});
  expect_error([&] { eval::read_motion_file(one, 22, 64); }, Status::invalid_argument, "1 frames");
  expect_error([&] { eval::read_motion_file((scratch() / "m.bvh").string(), 22, 64); }, Status::invalid_argument,
               "joint map");

  // An empty caption, and a recognizer checkpoint that is not one.
  train::MarTrainOptions tiny = small_run("two-steps", 2);
  train::train_recognizer(ctx(), tiny);
  const train::MarCheckpoint c = train::read_mar_checkpoint(tiny.out);
  auto mar = train::load_recognizer(ctx(), c);
  expect_error([&] { eval::embed_texts(ctx(), *mar, {"walk", ""}); }, Status::invalid_argument, "text 1");
  expect_error([&] { train::read_mar_checkpoint(good); }, Status::format_error, "good.npy");
  EXPECT_EQ(c.max_frames, 64);
  EXPECT_FALSE(c.classes.empty());
  for (const std::string& name : c.classes)  // lemmas ("clap") are words, not UNK
    for (const std::string& word : text::tokenize(name)) EXPECT_NE(c.vocabulary.id(word), text::Vocabulary::kUnk) << word;
}

}  // namespace
}  // namespace coamd::test
