// The training loop (train/loop.h) on the smallest network that learns: linear regression
// y = x w + b with two loss terms (MSE and L1 of the same prediction), so every part of the loop
// (batches, step seeds, AdamW with clipping, schedules, EMA, logs, checkpoints, resume) is
// exercised in milliseconds.
#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "io/atomic_file.h"
#include "expect_error.h"
#include "op_test.h"
#include "ops/linear.h"
#include "ops/elementwise.h"
#include "ops/loss.h"
#include "scratch.h"
#include "train/checkpoint.h"
#include "train/loop.h"

namespace coamd::test {
namespace {

namespace fs = std::filesystem;

const fs::path& scratch() {
  static const ScratchDir dir("loop");
  return dir.path();
}

constexpr const char* kFormat = "test-linear-1";

// Rows of x [N, D] and y = x w* + b* + noise drawn from `seed`, the parameters from `init_seed`.
class LinearRegression {
 public:
  static constexpr int kRows = 256, kDims = 5, kBatch = 8;
  explicit LinearRegression(uint64_t seed, uint64_t init_seed = 0) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<float> normal(0.0f, 1.0f);
    std::vector<float> w(kDims);
    for (float& v : w) v = normal(rng);
    const float b = normal(rng);
    for (int r = 0; r < kRows; ++r) {
      float y = b + 0.01f * normal(rng);
      for (int d = 0; d < kDims; ++d) {
        xs_.push_back(normal(rng));
        y += xs_.back() * w[d];
      }
      ys_.push_back(y);
    }
    store_.add("weight", {1, kDims});
    store_.add("bias", {1});
    store_.allocate(ctx());
    rng.seed(init_seed ^ seed);
    std::vector<float> init(kDims);
    for (float& v : init) v = 0.1f * normal(rng);
    upload(ctx(), store_.param("weight"), init);
    upload(ctx(), store_.param("bias"), std::vector<float>{0.0f});
    for (const char* name : {"x", "y", "pred", "mse", "l1", "total", "d_mse", "d_l1"}) {
      const std::string n = name;
      const Shape shape = n == "x" ? Shape{kBatch, kDims} : n == "mse" || n == "l1" || n == "total" ? Shape{1} : Shape{kBatch, 1};
      tensors_[n] = make_tensor(ctx(), shape, "linear." + n);
    }
  }

  // From step `nan_from` on the inputs are NaN.
  int64_t nan_from = -1;
  // > 0: the loss is mse + l1_weight * l1, computed on the device (Losses::total).
  float l1_weight = 0.0f;
  std::vector<uint64_t> seeds;        // the step seed of every forward pass
  std::vector<int64_t> batch_steps;   // the step of every batch

  train::Trainable trainable() {
    train::Trainable t;
    t.name = "train linear";
    t.params = &store_;
    t.loss_terms = {"mse", "l1"};
    t.batch = [this](std::mt19937_64& rng, int64_t step) {
      std::uniform_int_distribution<int> pick(0, kRows - 1);
      std::vector<float> x, y;
      for (int b = 0; b < kBatch; ++b) {
        const int r = pick(rng);
        x.insert(x.end(), xs_.begin() + r * kDims, xs_.begin() + (r + 1) * kDims);
        y.push_back(ys_[r]);
      }
      if (nan_from >= 0 && step >= nan_from) x[0] = std::nanf("");
      batch_steps.push_back(step);
      upload_x_(ctx(), t_("x"), x);
      upload_y_(ctx(), t_("y"), y);
    };
    t.forward = [this](uint64_t seed) {
      seeds.push_back(seed);
      ops::linear_forward(ctx(), t_("pred"), t_("x"), store_.param("weight"), store_.param("bias"));
      ops::regression_loss_forward(ctx(), ops::Regression::mse, t_("mse"), t_("pred"), t_("y"), Tensor{});
      ops::regression_loss_forward(ctx(), ops::Regression::l1, t_("l1"), t_("pred"), t_("y"), Tensor{});
      train::Losses losses{{t_("mse"), t_("l1")}, Tensor{}};
      if (l1_weight > 0) {
        ops::scale_forward(ctx(), t_("total"), t_("l1"), l1_weight);
        ops::axpy(ctx(), t_("total"), t_("mse"), 1.0f);
        losses.total = t_("total");
      }
      return losses;
    };
    t.backward = [this] {
      for (const auto& [kind, d] : {std::pair{ops::Regression::mse, "d_mse"}, std::pair{ops::Regression::l1, "d_l1"}}) {
        const float scale = kind == ops::Regression::l1 && l1_weight > 0 ? l1_weight : 1.0f;
        ops::regression_loss_backward(ctx(), kind, t_(d), t_("pred"), t_("y"), Tensor{}, 1.0f, scale);
        ops::linear_backward(ctx(), Tensor{}, store_.grad("weight"), store_.grad("bias"), t_(d), t_("x"),
                             store_.param("weight"));
      }
    };
    t.describe = [](io::Safetensors& f) {
      f.metadata["format"] = kFormat;
      f.metadata["config"] = "{}";
    };
    t.options = {{"batch", kBatch}};
    return t;
  }
  ParamStore& store() { return store_; }

 private:
  const Tensor& t_(const std::string& name) { return tensors_.at(name); }
  std::vector<float> xs_, ys_;
  ParamStore store_;
  std::map<std::string, Tensor> tensors_;
  StagedUpload<float> upload_x_, upload_y_;
};

train::LoopOptions run(const std::string& name, int64_t steps, uint64_t seed) {
  train::LoopOptions o;
  o.steps = steps;
  o.schedule.base_lr = 0.05f;
  o.schedule.warmup_steps = 3;
  o.adam.max_grad_norm = 1.0f;
  o.ema_decay = 0.9f;
  o.seed = seed;
  o.out = (scratch() / (name + ".safetensors")).string();
  o.log_csv = (scratch() / (name + ".csv")).string();
  o.log_every = 1;
  return o;
}

std::vector<std::string> lines_of(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::vector<std::string> fields(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream s(line);
  for (std::string f; std::getline(s, f, ',');) out.push_back(f);
  return out;
}

TEST(TrainLoop, ResumedRunReproducesTheUninterruptedRunBitForBit) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  LinearRegression whole_net(seed);
  train::Trainable whole_trainable = whole_net.trainable();
  const train::LoopReport whole = train::run_training(ctx(), whole_trainable, run("whole", 12, seed));

  LinearRegression first_net(seed);
  train::Trainable first_trainable = first_net.trainable();
  const train::LoopOptions first = run("split", 5, seed);
  const train::LoopReport a = train::run_training(ctx(), first_trainable, first);
  // A fresh network (other initial parameters) and another seed: the checkpoint decides.
  LinearRegression second_net(seed, 1);
  train::Trainable second_trainable = second_net.trainable();
  const io::Safetensors resume = train::read_checkpoint(first.out, kFormat, "a test checkpoint");
  train::LoopOptions second = run("split", 12, seed + 1);
  second.resume = &resume;
  const train::LoopReport b = train::run_training(ctx(), second_trainable, second);

  ASSERT_EQ(whole.losses.size(), 12u);
  ASSERT_EQ(a.losses.size(), 5u);
  ASSERT_EQ(b.losses.size(), 7u);
  EXPECT_EQ(b.first_step, 5);
  EXPECT_EQ(b.steps, 12);
  for (int i = 0; i < 12; ++i) {
    const float got = i < 5 ? a.losses[i] : b.losses[i - 5];
    EXPECT_EQ(0, std::memcmp(&got, &whole.losses[i], 4)) << "step " << i << ": " << got << " vs " << whole.losses[i];
    const uint64_t got_seed = i < 5 ? first_net.seeds[i] : second_net.seeds[i - 5];
    EXPECT_EQ(got_seed, whole_net.seeds[i]) << "step seed " << i;
    EXPECT_EQ(whole_net.seeds[i], train::step_seed(seed, i));
    EXPECT_EQ(i < 5 ? first_net.batch_steps[i] : second_net.batch_steps[i - 5], i);
  }
  const io::Safetensors x = io::read_safetensors(run("whole", 12, seed).out);
  const io::Safetensors y = io::read_safetensors(second.out);
  ASSERT_EQ(x.tensors().size(), y.tensors().size());
  for (const auto& [name, t] : x.tensors()) EXPECT_EQ(t.f32, y.tensor(name).f32) << name;
  for (const char* key : {"train.step", "train.rng", "train.options", "format", "config"})
    EXPECT_EQ(x.meta(key), y.meta(key)) << key;
  EXPECT_EQ(x.meta("train.step"), "12");
  EXPECT_TRUE(x.has("weight") && x.has("ema.weight") && x.has("optim.m") && x.has("optim.v"));
  EXPECT_TRUE(train::has_ema(x));
  // The resumed log continues the first: a header and twelve rows, steps 1..12.
  const std::vector<std::string> log = lines_of(second.log_csv);
  ASSERT_EQ(log.size(), 13u);
  for (int s = 1; s <= 12; ++s) EXPECT_EQ(fields(log[s])[0], std::to_string(s));
}

// A non-finite loss stops the run before the next checkpoint: the last one on disk is the one of
// step 8, byte for byte what a clean 8-step run writes, and no temporary file is left beside it.
TEST(TrainLoop, NonFiniteLossStopsTheRunAndLeavesTheLastCheckpointWhole) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  fs::create_directories(scratch() / "clean");
  fs::create_directories(scratch() / "nan");
  LinearRegression clean_net(seed);
  train::Trainable clean = clean_net.trainable();
  train::LoopOptions clean_options = run("clean/run", 8, seed);
  clean_options.log_csv.clear();
  train::run_training(ctx(), clean, clean_options);

  LinearRegression bad_net(seed);
  bad_net.nan_from = 10;
  train::Trainable bad = bad_net.trainable();
  train::LoopOptions bad_options = run("nan/run", 20, seed);
  bad_options.log_csv.clear();
  bad_options.log_every = 0;
  bad_options.checkpoint_every = 4;
  expect_error([&] { train::run_training(ctx(), bad, bad_options); }, Status::numeric_error, {"train linear", "step 10"});
  EXPECT_EQ(io::read_file(bad_options.out), io::read_file(clean_options.out));
  std::vector<std::string> files;
  for (const auto& entry : fs::directory_iterator(scratch() / "nan")) files.push_back(entry.path().filename().string());
  EXPECT_EQ(files, std::vector<std::string>{"run.safetensors"});

  // A checkpoint that cannot be written (its directory is a file) fails naming it.
  LinearRegression net(seed);
  train::Trainable trainable = net.trainable();
  train::LoopOptions unwritable = run("unused", 2, seed);
  unwritable.out = clean_options.out + "/under-a-file.safetensors";
  unwritable.log_csv.clear();
  expect_error([&] { train::run_training(ctx(), trainable, unwritable); }, Status::io_error, {"under-a-file"});
}

// The optimiser gets the schedule's rate of each step: logged lr = schedule.at(step - 1), and a
// multistep decay to zero at step 6 freezes the parameters from there on, bit for bit.
TEST(TrainLoop, EachStepUsesTheScheduleRate) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  train::LoopOptions frozen = run("multistep", 12, seed);
  frozen.schedule.kind = train::LrSchedule::multistep;
  frozen.schedule.milestones = {6};
  frozen.schedule.gamma = 0.0f;
  frozen.ema_decay = 0.0f;
  train::LoopOptions stopped = frozen;
  stopped.steps = 6;
  stopped.out = (scratch() / "multistep-6.safetensors").string();
  stopped.log_csv.clear();
  for (const train::LoopOptions* o : {&frozen, &stopped}) {
    LinearRegression net(seed);
    train::Trainable t = net.trainable();
    train::run_training(ctx(), t, *o);
  }
  const io::Safetensors a = io::read_safetensors(frozen.out), b = io::read_safetensors(stopped.out);
  EXPECT_EQ(a.f32("weight"), b.f32("weight"));
  EXPECT_EQ(a.f32("bias"), b.f32("bias"));
  EXPECT_NE(a.f32("optim.m"), b.f32("optim.m"));  // gradients kept flowing into the moments

  train::LoopOptions cosine = run("cosine", 10, seed);
  cosine.schedule.kind = train::LrSchedule::cosine;
  cosine.schedule.total_steps = 10;
  cosine.schedule.min_lr = 1e-3f;
  LinearRegression net(seed);
  train::Trainable t = net.trainable();
  train::run_training(ctx(), t, cosine);
  for (const train::LoopOptions* o : {&frozen, &cosine}) {
    const std::vector<std::string> log = lines_of(o->log_csv);
    ASSERT_EQ(log.size(), size_t(o->steps + 1)) << o->log_csv;
    for (int64_t s = 1; s <= o->steps; ++s)
      EXPECT_EQ(std::stof(fields(log[s])[4]), o->schedule.at(s - 1)) << o->log_csv << " step " << s;
  }
}

// Rows at every log_every-th step and the last; the loss column is the report's loss: the sum of
// the term columns, or the network's own total (here mse + 0.25 l1); one progress line per row.
class TrainLoopLog : public ::testing::TestWithParam<float> {};

TEST_P(TrainLoopLog, RowsAndProgressLines) {
  const uint64_t seed = fresh_seed();
  const float l1_weight = GetParam();
  SCOPED_TRACE("seed " + std::to_string(seed) + ", l1 weight " + std::to_string(l1_weight));
  LinearRegression net(seed);
  net.l1_weight = l1_weight;
  train::Trainable t = net.trainable();
  train::LoopOptions o = run("log-" + std::to_string(l1_weight > 0), 10, seed);
  o.log_every = 3;
  std::ostringstream progress;
  const train::LoopReport r = train::run_training(ctx(), t, o, &progress);
  ASSERT_EQ(r.losses.size(), 10u);
  const std::vector<std::string> log = lines_of(o.log_csv);
  ASSERT_EQ(log.size(), 5u);
  EXPECT_EQ(log[0], "step,loss,mse,l1,lr,elapsed_s");
  const int steps[] = {3, 6, 9, 10};
  std::istringstream lines(progress.str());
  for (int i = 0; i < 4; ++i) {
    const std::vector<std::string> row = fields(log[i + 1]);
    ASSERT_EQ(row.size(), 6u) << log[i + 1];
    EXPECT_EQ(std::stoi(row[0]), steps[i]);
    EXPECT_EQ(std::stof(row[1]), r.losses[steps[i] - 1]) << log[i + 1];
    const float mse = std::stof(row[2]), l1 = std::stof(row[3]);
    if (l1_weight > 0)
      EXPECT_NEAR(mse + l1_weight * l1, std::stof(row[1]), 1e-6f * std::stof(row[1])) << log[i + 1];
    else
      EXPECT_EQ(mse + l1, std::stof(row[1])) << log[i + 1];
    EXPECT_GE(std::stod(row[5]), 0.0);
    std::string line;
    ASSERT_TRUE(std::getline(lines, line));
    EXPECT_EQ(line.rfind("step " + std::to_string(steps[i]) + "/10  loss ", 0), 0u) << line;
    EXPECT_NE(line.find("(mse "), std::string::npos) << line;
    EXPECT_NE(line.find(" l1 "), std::string::npos) << line;
  }
  std::string extra;
  EXPECT_FALSE(std::getline(lines, extra)) << extra;
}
INSTANTIATE_TEST_SUITE_P(SummedAndWeighted, TrainLoopLog, ::testing::Values(0.0f, 0.25f));

// The wiring as a whole: the regression fits (noise 0.01: the MSE falls by orders of magnitude).
TEST(TrainLoop, TheLinearRegressionFits) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  LinearRegression net(seed);
  train::Trainable t = net.trainable();
  train::LoopOptions o = run("fit", 300, seed);
  o.log_every = 0;
  o.log_csv.clear();
  o.schedule.kind = train::LrSchedule::cosine;
  o.schedule.total_steps = 300;
  const train::LoopReport r = train::run_training(ctx(), t, o);
  ASSERT_EQ(r.losses.size(), 300u);
  double first = 0, last = 0;
  for (int i = 0; i < 10; ++i) first += r.losses[i], last += r.losses[290 + i];
  EXPECT_LT(last, 0.01 * first) << "first 10 steps " << first / 10 << ", last 10 " << last / 10;
}

// Two networks on one loop: the second a Trainable::Part (own AdamW, EMA and prefixed checkpoint
// tensors), with a held-out evaluation every 4 steps; a run resumed at step 6 reproduces the
// uninterrupted one bit for bit, parts and evaluations included, and both networks fit.
train::Trainable with_part(LinearRegression& a, LinearRegression& b, int& evaluations) {
  train::Trainable t = a.trainable();
  const train::Trainable second = b.trainable();
  t.parts.push_back({"second.", &b.store()});
  t.loss_terms = {"mse", "l1", "mse2", "l1_2"};
  t.batch = [first = t.batch, second](std::mt19937_64& rng, int64_t step) {
    first(rng, step);
    second.batch(rng, step);
  };
  t.forward = [first = t.forward, second](uint64_t seed) {
    train::Losses l = first(seed);
    const train::Losses m = second.forward(seed);
    l.terms.insert(l.terms.end(), m.terms.begin(), m.terms.end());
    return l;
  };
  t.backward = [first = t.backward, second] {
    first();
    second.backward();
  };
  t.eval_terms = {"heldout_bias", "heldout_bias2"};
  t.evaluate = [&a, &b, &evaluations] {
    ++evaluations;
    return std::vector<float>{download(ctx(), a.store().param("bias"))[0], download(ctx(), b.store().param("bias"))[0]};
  };
  return t;
}

train::LoopOptions evaluated_run(const std::string& name, int64_t steps, uint64_t seed) {
  train::LoopOptions o = run(name, steps, seed);
  o.eval_every = 4;
  o.log_every = 50;
  return o;
}

TEST(TrainLoop, PartsAndEvaluationsResumeExactly) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  int evaluations = 0;
  LinearRegression wa(seed), wb(seed + 1);
  train::Trainable whole_t = with_part(wa, wb, evaluations);
  const train::LoopOptions whole_o = evaluated_run("parts-whole", 200, seed);
  const train::LoopReport whole = train::run_training(ctx(), whole_t, whole_o);
  EXPECT_EQ(evaluations, 50);
  ASSERT_EQ(whole.eval_steps.size(), 50u);
  EXPECT_EQ(whole.eval_steps[0], 4);
  EXPECT_EQ(whole.eval_steps.back(), 200);

  LinearRegression fa(seed), fb(seed + 1);
  train::Trainable first_t = with_part(fa, fb, evaluations);
  const train::LoopOptions first_o = evaluated_run("parts-split", 6, seed);
  const train::LoopReport a = train::run_training(ctx(), first_t, first_o);
  EXPECT_EQ(a.eval_steps, (std::vector<int64_t>{4, 6}));
  LinearRegression sa(seed, 1), sb(seed + 1, 1);
  train::Trainable second_t = with_part(sa, sb, evaluations);
  const io::Safetensors resume = train::read_checkpoint(first_o.out, kFormat, "a test checkpoint");
  EXPECT_TRUE(resume.has("second.weight") && resume.has("ema.second.weight") && resume.has("second.optim.m") &&
              resume.has("second.optim.v") && resume.has("optim.m"));
  train::LoopOptions second_o = first_o;
  second_o.steps = 200;
  second_o.resume = &resume;
  const train::LoopReport b = train::run_training(ctx(), second_t, second_o);
  for (size_t i = 0; i < whole.losses.size(); ++i) {
    const float got = i < 6 ? a.losses[i] : b.losses[i - 6];
    EXPECT_EQ(0, std::memcmp(&got, &whole.losses[i], 4)) << "step " << i;
  }
  ASSERT_EQ(b.eval_steps.size(), 49u);
  EXPECT_EQ(b.evals, std::vector<std::vector<float>>(whole.evals.begin() + 1, whole.evals.end()));
  const io::Safetensors x = io::read_safetensors(whole_o.out), y = io::read_safetensors(second_o.out);
  for (const auto& [name, t] : x.tensors()) EXPECT_EQ(t.f32, y.tensor(name).f32) << name;
  // Both networks learnt (each part has its own optimizer), and the log carries the held-out
  // columns, blank on rows without an evaluation (step 50 is not a multiple of 4).
  EXPECT_LT(whole.losses.back(), 0.05f * whole.losses.front());
  const std::vector<std::string> log = lines_of(whole_o.log_csv);
  EXPECT_EQ(log[0], "step,loss,mse,l1,mse2,l1_2,heldout_bias,heldout_bias2,lr,elapsed_s");
  EXPECT_EQ(fields(log[1])[0], "4");
  EXPECT_FALSE(fields(log[1])[6].empty());
  bool blank = false;
  for (const std::string& line : log)
    if (fields(line)[0] == "50") blank = fields(line)[6].empty() && fields(line)[7].empty();
  EXPECT_TRUE(blank);
}

TEST(TrainLoop, BadNetworksAndOptionsAreRejected) {
  const uint64_t seed = fresh_seed();
  LinearRegression net(seed);
  train::Trainable good = net.trainable();
  train::LoopOptions o = run("bad", 2, seed);
  train::LoopOptions no_out = o;
  no_out.out.clear();
  expect_error([&] { train::run_training(ctx(), good, no_out); }, Status::invalid_argument, {"train linear", "output"});
  train::LoopOptions ema = o;
  ema.ema_decay = 1.0f;
  expect_error([&] { train::run_training(ctx(), good, ema); }, Status::invalid_argument, {"EMA"});
  train::Trainable no_forward = good;
  no_forward.forward = nullptr;
  expect_error([&] { train::run_training(ctx(), no_forward, o); }, Status::invalid_argument, {"forward"});
  train::Trainable three_terms = good;
  three_terms.loss_terms.push_back("extra");
  expect_error([&] { train::run_training(ctx(), three_terms, o); }, Status::invalid_argument, {"2 loss terms, not 3"});
  train::Trainable no_format = good;
  no_format.describe = [](io::Safetensors&) {};
  expect_error([&] { train::run_training(ctx(), no_format, o); }, Status::invalid_argument, {"format"});
  EXPECT_FALSE(fs::exists(o.out));

  // Checkpoints of another network, or with a damaged training state, name the file.
  train::run_training(ctx(), good, o);
  expect_error([&] { train::read_checkpoint(o.out, "coamd-ae-1", "an autoencoder checkpoint"); },
               Status::format_error, {o.out, kFormat, "an autoencoder checkpoint"});
  io::Safetensors damaged = train::read_checkpoint(o.out, kFormat, "a test checkpoint");
  damaged.metadata["train.step"] = "7x";
  expect_error([&] { train::checkpoint_step(damaged); }, Status::format_error, {o.out, "7x"});
  damaged.metadata["train.rng"] = "not a state";
  expect_error([&] { train::read_rng(damaged); }, Status::format_error, {o.out, "train.rng"});
  damaged.metadata.erase("train.options");
  expect_error([&] { train::checkpoint_seed(damaged); }, Status::format_error, {o.out, "train.options"});
}

}  // namespace
}  // namespace coamd::test
