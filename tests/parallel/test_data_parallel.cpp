// Data-parallel training (issue 17, train/replicas.h) on every trainer (autoencoder, generator,
// recognizer, evaluator), tiny presets: replicas of one run against one process with the same global batch,
// resume across replica counts, the batch's divisibility, and a replica that stops (the AE's). Under mpirun (ctest's
// parallel_mpi2: `mpirun -np 2 test_parallel`) the replicas are the job's ranks; run plainly they
// are threads of this process with a context each (several devices of one machine).
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <functional>
#include <memory>
#include <thread>
#include <utility>

#include "expect_error.h"
#include "io/safetensors.h"
#include "op_test.h"
#include "runtime/context.h"
#include "synth_fixture.h"
#include "random_checkpoints.h"
#include "train/ae_trainer.h"
#include "train/evaluator_trainer.h"
#include "train/gen_trainer.h"
#include "train/mar_trainer.h"
#include "train/replicas.h"

namespace coamd::test {
namespace {

namespace fs = std::filesystem;

// The job's replicas when mpirun started this process (joined before the tests, left after).
std::unique_ptr<train::Replicas>& mpi_world() {
  static std::unique_ptr<train::Replicas> world;
  return world;
}

// Every replica's barrier: a sum of nothing.
void barrier() {
  std::vector<float> none(1, 0.0f);
  if (mpi_world()) mpi_world()->sum(none, "test barrier");
}

int rank() { return mpi_world() ? mpi_world()->rank() : 0; }

// One directory for every rank of a job (they share the launcher as parent), written by rank 0
// and removed by it when the tests end.
bool scratch_made = false;
const fs::path& scratch() {
  static const fs::path dir = [] {
    const fs::path d = fs::path(COAMD_BINARY_DIR) / "test-scratch" / ("parallel-" + std::to_string(::getppid()));
    if (rank() == 0) {
      fs::remove_all(d);
      fs::create_directories(d);
      write_test_synth(d, 40, 5, 96);
    }
    barrier();
    scratch_made = true;
    return d;
  }();
  return dir;
}

class MpiEnvironment : public ::testing::Environment {
 public:
  void SetUp() override {
    // Generous: a rank waits at barriers while rank 0 alone trains the one-process references.
    if (train::launched_by_mpi()) mpi_world() = train::join_mpi(300);
  }
  void TearDown() override {
    if (scratch_made) {
      barrier();  // every rank is done with it
      if (rank() == 0) fs::remove_all(scratch());
    }
    mpi_world().reset();
  }
};
const auto* const kMpiEnvironment = ::testing::AddGlobalTestEnvironment(new MpiEnvironment);

// What every tiny run shares: the test set, dropout 0 (device randomness is per replica: without
// it the runs compute the same function), a short warm-up, clipping (the clipped norm must be the
// whole batch's), the EMA, a seed that is the same on every rank (they get the same flags) and
// the checkpoint `file` in the scratch directory.
template <class Options>
Options tiny_options(const std::string& file, int steps, int batch, uint64_t seed) {
  Options o;
  o.data_dir = (scratch() / "synth").string();
  o.preset = "tiny";
  o.dropout = 0.0f;
  o.steps = steps;
  o.batch = batch;
  o.warmup = 2;
  o.lr = 2e-3f;
  o.schedule = "constant";
  o.max_grad_norm = 1.0f;
  o.ema_decay = 0.9f;
  o.eval_every = 0;
  o.seed = seed + GTEST_FLAG_GET(random_seed);
  o.log_every = 0;
  o.out = (scratch() / (file + ".safetensors")).string();
  return o;
}

train::AeTrainOptions tiny_run(const std::string& name, int steps, int batch = 4) {
  train::AeTrainOptions o = tiny_options<train::AeTrainOptions>(name, steps, batch, 21);
  o.window = 16;
  return o;
}

// Runs `body` as every replica of a run of `count`: under mpirun as this rank (the job has
// `count` ranks), else on `count` threads with a context each. The replicas' errors, by rank
// (only this rank's under mpirun).
std::vector<std::exception_ptr> on_replicas(int count, const std::function<void(train::Replicas*, Context&)>& body,
                                            double timeout_s = 60) {
  if (mpi_world()) {
    EXPECT_EQ(mpi_world()->count(), count) << "run this test under mpirun -np " << count;
    try {
      body(mpi_world().get(), ctx());
    } catch (...) {
      return {std::current_exception()};
    }
    return {nullptr};
  }
  return train::run_local_replicas(std::vector<std::string>(count), timeout_s,
                                   [&](train::Replicas& r, Context& c) { body(&r, c); });
}

void rethrow_any(const std::vector<std::exception_ptr>& errors) {
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
}

// The trained parameters of a checkpoint, in name order (the optimizer's moments and the EMA apart).
std::vector<double> parameters(const std::string& path) {
  const io::Safetensors f = io::read_safetensors(path);
  std::vector<double> out;
  for (const auto& [name, t] : f.tensors())
    if (name.rfind("optim.", 0) != 0 && name.rfind("ema.", 0) != 0) out.insert(out.end(), t.f32.begin(), t.f32.end());
  return out;
}

// AdamW's first moments (every store's), the gradients' running mean: where the parameters hide the
// gradient's scale (AdamW's steps are nearly scale-free), the moments show it.
std::vector<double> first_moments(const std::string& path) {
  const io::Safetensors f = io::read_safetensors(path);
  std::vector<double> out;
  for (const auto& [name, t] : f.tensors()) {
    const std::string suffix = "optim.m";
    if (name.size() >= suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0)
      out.insert(out.end(), t.f32.begin(), t.f32.end());
  }
  return out;
}

double distance(const std::vector<double>& a, const std::vector<double>& b) {
  EXPECT_EQ(a.size(), b.size());
  double s = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(s);
}

// The stated tolerance (docs/scale-out.md): replicas and one process differ by the fp32 rounding of
// their sums. The first compared step's loss (the same parameters) stays within 1e-5 relative.
// AdamW's first steps are about lr x sign(g), so where a gradient is at rounding level its sign,
// and that element's step, can flip: the parameters stay within 5e-2 of the run's whole update in
// L2 (measured 7e-7 to 3e-2 over seeds), and the later steps' losses within 1e-4 relative
// (measured up to 1.8e-5: the AE at --gtest_random_seed=5, step 3).
// AdamW's first moments (the gradients' running mean, whose scale the parameters hardly show) stay
// within kMomentTolerance of the one-process run's in L2, relative (a gradient off by a factor of
// the replica count would be 0.5 off).
constexpr double kParameterTolerance = 5e-2, kFirstLossTolerance = 1e-5, kLossTolerance = 1e-4,
                 kMomentTolerance = 5e-2;

void expect_same_run(const std::string& a, const std::string& b, const std::string& init) {
  const std::vector<double> pa = parameters(a), pb = parameters(b), p0 = parameters(init);
  const double update = distance(pb, p0);
  ASSERT_GT(update, 0.0) << "the run did not move the parameters";
  const double off = distance(pa, pb) / update;
  std::printf("%s vs %s: |difference| / |update| = %.3g\n", fs::path(a).filename().c_str(),
              fs::path(b).filename().c_str(), off);
  EXPECT_LT(off, kParameterTolerance) << a << " vs " << b << ": update " << update;
  const std::vector<double> ma = first_moments(a), mb = first_moments(b);
  ASSERT_FALSE(mb.empty()) << b << " has no optimizer moments";
  const double moment_off = distance(ma, mb) / distance(mb, std::vector<double>(mb.size(), 0.0));
  std::printf("  first moments: |difference| / |moment| = %.3g\n", moment_off);
  EXPECT_LT(moment_off, kMomentTolerance) << a << " vs " << b;
}

void expect_bitwise_equal(const std::string& a, const std::string& b) {
  const io::Safetensors x = io::read_safetensors(a), y = io::read_safetensors(b);
  ASSERT_EQ(x.tensors().size(), y.tensors().size());
  for (const auto& [name, t] : x.tensors()) EXPECT_TRUE(t.f32 == y.tensor(name).f32) << name;
  EXPECT_EQ(x.meta("train.rng"), y.meta("train.rng"));
}

void expect_close_losses(const std::vector<float>& a, const std::vector<float>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i)
    EXPECT_NEAR(a[i], b[i], (i == 0 ? kFirstLossTolerance : kLossTolerance) * std::fabs(b[i])) << "step " << i;
}

constexpr int kSteps = 6, kReplicas = 2;

// A trainer under test: its tiny runs' options (by name and step count) and its training call.
template <class Options>
struct Trainer {
  std::function<Options(const std::string& name, int steps)> run;
  std::function<train::LoopReport(Context&, const Options&)> train;
};

const Trainer<train::AeTrainOptions>& autoencoder() {
  static const Trainer<train::AeTrainOptions> t{
      [](const std::string& name, int steps) { return tiny_run(name, steps); },
      [](Context& c, const train::AeTrainOptions& o) -> train::LoopReport { return train::train_autoencoder(c, o); }};
  return t;
}

// The generator over a random tiny autoencoder and recognizer (rank 0 saves them once), with its
// length predictor: the flow loss is a mean over the masked tokens, whose count differs between
// shards, so the shards' weights decide whether the replicas follow the one-process run.
train::GenTrainOptions tiny_generator_run(const std::string& name, int steps) {
  static const std::pair<std::string, std::string> frozen = [] {
    const std::string data = (scratch() / "synth").string(), ae = (scratch() / "gen-ae.safetensors").string(),
                      text = (scratch() / "gen-text.safetensors").string();
    if (rank() == 0) {
      save_random_autoencoder(data, ae, 3);
      save_random_recognizer(data, text);
    }
    barrier();
    return std::make_pair(ae, text);
  }();
  train::GenTrainOptions o = tiny_options<train::GenTrainOptions>("gen-" + name, steps, 4, 23);
  o.ae = frozen.first;
  o.text = frozen.second;
  o.cache_dir = (scratch() / "gen-cache").string();  // latents and captions encoded once
  o.max_frames = 64;
  // (dropout 0 matters most here: the transformer's dropout is the one draw each shard makes its own)
  return o;
}

const Trainer<train::GenTrainOptions>& generator() {
  static const Trainer<train::GenTrainOptions> t{
      tiny_generator_run,
      [](Context& c, const train::GenTrainOptions& o) -> train::LoopReport { return train::train_generator(c, o); }};
  return t;
}

// The recognizer: its losses are InfoNCE over the whole batch (every other clip a negative, false
// negatives removed), so each replica needs every replica's embeddings.
train::MarTrainOptions tiny_recognizer_run(const std::string& name, int steps) {
  train::MarTrainOptions o = tiny_options<train::MarTrainOptions>("mar-" + name, steps, 6, 25);
  o.max_frames = 64;
  return o;
}

const Trainer<train::MarTrainOptions>& recognizer() {
  static const Trainer<train::MarTrainOptions> t{
      tiny_recognizer_run,
      [](Context& c, const train::MarTrainOptions& o) -> train::LoopReport { return train::train_recognizer(c, o); }};
  return t;
}

// The evaluator: its hinge loss pairs clip i's text with clip i + shift's motion across the batch.
train::EvaluatorTrainOptions tiny_evaluator_run(const std::string& name, int steps) {
  train::EvaluatorTrainOptions o = tiny_options<train::EvaluatorTrainOptions>("evaluator-" + name, steps, 6, 27);
  o.max_frames = 64;
  o.max_grad_norm = 0.0f;  // its margin-10 hinge's gradients are always clipped, which would hide their scale
  return o;
}

const Trainer<train::EvaluatorTrainOptions>& evaluator() {
  static const Trainer<train::EvaluatorTrainOptions> t{
      tiny_evaluator_run, [](Context& c, const train::EvaluatorTrainOptions& o) -> train::LoopReport {
        return train::train_evaluator(c, o);
      }};
  return t;
}

// One process, the whole batch: the reference (rank 0 computes it, the others wait).
template <class Options>
train::LoopReport alone(const Trainer<Options>& trainer, const Options& o) {
  train::LoopReport report;
  if (rank() == 0) report = trainer.train(ctx(), o);
  barrier();
  return report;
}

// Trains `options` on kReplicas replicas; replica 0's report.
template <class Options>
train::LoopReport on_two(const Trainer<Options>& trainer, const Options& options) {
  train::LoopReport report;
  rethrow_any(on_replicas(kReplicas, [&](train::Replicas* r, Context& c) {
    Options o = options;
    o.replicas = r;
    const train::LoopReport got = trainer.train(c, o);
    if (r->rank() == 0) report = got;
  }));
  barrier();
  return report;
}

template <class Options>
void expect_replicas_train_like_one_process(const Trainer<Options>& trainer) {
  const Options init = trainer.run("init", 0), whole = trainer.run("whole", kSteps), split = trainer.run("split", kSteps);
  alone(trainer, init);
  const train::LoopReport reference = alone(trainer, whole);
  const train::LoopReport report = on_two(trainer, split);
  if (rank() != 0) return;
  EXPECT_EQ(report.replicas, kReplicas);
  EXPECT_GT(report.sum_seconds, 0.0);
  expect_close_losses(report.losses, reference.losses);  // the mean over the global batch
  expect_same_run(split.out, whole.out, init.out);
}

template <class Options>
void expect_two_replicas_resume_on_two_exactly_and_on_one(const Trainer<Options>& trainer) {
  const Options init = trainer.run("resume-init", 0);
  alone(trainer, init);
  const Options whole = trainer.run("resume-whole", kSteps), half = trainer.run("resume-half", kSteps / 2);
  const std::vector<float> whole_losses = on_two(trainer, whole).losses;
  on_two(trainer, half);
  Options on_two_options = trainer.run("resume-two", kSteps);
  on_two_options.resume = half.out;
  const std::vector<float> resumed_losses = on_two(trainer, on_two_options).losses;
  Options on_one = trainer.run("resume-one", kSteps);
  on_one.resume = half.out;
  const train::LoopReport one = alone(trainer, on_one);
  if (rank() != 0) return;
  expect_bitwise_equal(on_two_options.out, whole.out);
  ASSERT_EQ(resumed_losses.size(), size_t(kSteps - kSteps / 2));
  for (size_t i = 0; i < resumed_losses.size(); ++i)
    EXPECT_EQ(0, std::memcmp(&resumed_losses[i], &whole_losses[kSteps / 2 + i], 4)) << "step " << kSteps / 2 + i;
  EXPECT_EQ(one.first_step, kSteps / 2);
  EXPECT_EQ(one.replicas, 1);
  expect_close_losses(one.losses, {whole_losses.begin() + kSteps / 2, whole_losses.end()});
  expect_same_run(on_one.out, whole.out, init.out);
}

TEST(DataParallel, TwoReplicasTrainLikeOneProcessWithTheWholeBatch) {
  expect_replicas_train_like_one_process(autoencoder());
}

TEST(DataParallel, RunsWithTheSameReplicaCountAreBitIdentical) {
  for (const char* name : {"first", "second"}) on_two(autoencoder(), tiny_run(name, 4));
  if (rank() == 0) expect_bitwise_equal(tiny_run("first", 4).out, tiny_run("second", 4).out);
}

TEST(DataParallel, ACheckpointOfTwoReplicasResumesOnTwoExactlyAndOnOne) {
  expect_two_replicas_resume_on_two_exactly_and_on_one(autoencoder());
}

TEST(DataParallelGenerator, TwoReplicasTrainLikeOneProcessWithTheWholeBatch) {
  expect_replicas_train_like_one_process(generator());
}

TEST(DataParallelGenerator, ACheckpointOfTwoReplicasResumesOnTwoExactlyAndOnOne) {
  expect_two_replicas_resume_on_two_exactly_and_on_one(generator());
}

TEST(DataParallelRecognizer, TwoReplicasTrainLikeOneProcessWithTheWholeBatch) {
  expect_replicas_train_like_one_process(recognizer());
}

TEST(DataParallelRecognizer, ACheckpointOfTwoReplicasResumesOnTwoExactlyAndOnOne) {
  expect_two_replicas_resume_on_two_exactly_and_on_one(recognizer());
}

TEST(DataParallelEvaluator, TwoReplicasTrainLikeOneProcessWithTheWholeBatch) {
  expect_replicas_train_like_one_process(evaluator());
}

TEST(DataParallel, TheGlobalBatchMustBeAMultipleOfTheReplicas) {
  const std::vector<std::exception_ptr> errors = on_replicas(kReplicas, [&](train::Replicas* r, Context& c) {
    train::AeTrainOptions o = tiny_run("odd", 2, 3);
    o.replicas = r;
    train::train_autoencoder(c, o);
  });
  for (const std::exception_ptr& e : errors)
    expect_error([&] { std::rethrow_exception(e); }, Status::invalid_argument,
                 {"train ae", "global batch (3)", "multiple of the 2 replicas"});
  barrier();
  EXPECT_FALSE(fs::exists(tiny_run("odd", 2, 3).out));
}

// A replica that hangs at its `hangs_at`-th sum (a lost machine): it never arrives there, and
// fails only after `seconds`.
class HangingReplica final : public train::Replicas {
 public:
  HangingReplica(train::Replicas& inner, int hangs_at, double seconds)
      : inner_(inner), hangs_at_(hangs_at), seconds_(seconds) {}
  int rank() const override { return inner_.rank(); }
  int count() const override { return inner_.count(); }
  void sum(std::vector<float>& values, const std::string& what) override {
    if (++sums_ == hangs_at_) {
      std::this_thread::sleep_for(std::chrono::duration<double>(seconds_));
      throw std::runtime_error("replica " + std::to_string(rank()) + " hung");
    }
    inner_.sum(values, what);
  }

 private:
  train::Replicas& inner_;
  int hangs_at_;
  double seconds_;
  int sums_ = 0;
};

// In-process replicas only: a rank of an MPI job that hangs is the CLI's test (parallel_mpi2_stalled_rank).
TEST(DataParallel, AReplicaThatHangsMidRunMakesTheOthersFailWithinTheTimeout) {
  if (mpi_world()) GTEST_SKIP() << "under mpirun the CLI test parallel_mpi2_stalled_rank covers a rank that hangs";
  const auto start = std::chrono::steady_clock::now();
  const std::vector<std::exception_ptr> errors = on_replicas(
      kReplicas,
      [&](train::Replicas* r, Context& c) {
        HangingReplica hanging(*r, r->rank() == 1 ? 4 : 0, 4.0);  // after the start check and 2 steps
        train::AeTrainOptions o = tiny_run("hangs-" + std::to_string(r->rank()), 8);
        o.replicas = &hanging;
        train::train_autoencoder(c, o);
      },
      2.0);
  ASSERT_TRUE(errors[1]);
  expect_error([&] { if (errors[0]) std::rethrow_exception(errors[0]); }, Status::io_error,
               {"gradients of step 2", "replica 0 of 2 waited", "stopped"});
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 60.0);
  EXPECT_FALSE(fs::exists(tiny_run("hangs-0", 8).out));
}

TEST(DataParallel, AReplicaThatFailsStopsTheOthersAtOnce) {
  if (mpi_world()) GTEST_SKIP() << "in-process replicas: under mpirun the launcher ends the job";
  const auto start = std::chrono::steady_clock::now();
  const std::vector<std::exception_ptr> errors = on_replicas(
      kReplicas,
      [&](train::Replicas* r, Context& c) {
        train::AeTrainOptions o = tiny_run("fails-" + std::to_string(r->rank()), 8);
        if (r->rank() == 1) o.data_dir = (scratch() / "no such data").string();
        o.replicas = r;
        train::train_autoencoder(c, o);
      },
      600.0);
  ASSERT_TRUE(errors[1]);
  expect_error([&] { if (errors[0]) std::rethrow_exception(errors[0]); }, Status::io_error,
               {"replica 0 of 2 stops", "another replica failed"});
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 60.0)
      << "not the 600 s timeout";
}

// In-process only: under mpirun the rank that does not see the disagreement would time out.
TEST(DataParallel, ReplicasThatStartDifferentRunsAreRefused) {
  if (mpi_world()) GTEST_SKIP() << "the replica that does not see the disagreement waits out its timeout";
  const std::vector<std::exception_ptr> errors = on_replicas(
      kReplicas,
      [&](train::Replicas* r, Context& c) {
        train::AeTrainOptions o = tiny_run("disagree-" + std::to_string(r->rank()), 4);
        o.seed += r->rank();  // other initial parameters
        o.replicas = r;
        train::train_autoencoder(c, o);
      },
      2.0);
  int refused = 0;
  for (const std::exception_ptr& e : errors) {
    ASSERT_TRUE(e) << "every replica fails: one refuses, the other waits out its timeout";
    try {
      std::rethrow_exception(e);
    } catch (const Error& error) {
      const std::string what = error.what();
      if (what.find("starts another run than the others") != std::string::npos) {
        EXPECT_EQ(error.status(), Status::invalid_argument) << what;
        ++refused;
      } else {
        EXPECT_NE(what.find("waited"), std::string::npos) << what;
      }
    }
  }
  EXPECT_GE(refused, 1);
  EXPECT_FALSE(fs::exists(tiny_run("disagree-0", 4).out));
}

TEST(DataParallel, LocalSumsAreTheSameBitsOnEveryReplicaInRankOrder) {
  std::vector<std::unique_ptr<train::Replicas>> replicas = train::local_replicas(3, 10);
  // (1e8 + 1) - 1e8 is 0 in fp32, (1e8 - 1e8) + 1 is 1: the sum is in rank order whoever arrives last.
  const float values[3] = {1e8f, 1.0f, -1e8f};
  std::vector<std::vector<float>> got(3);
  std::vector<std::thread> threads;
  for (int r = 0; r < 3; ++r)
    threads.emplace_back([&, r] {
      std::this_thread::sleep_for(std::chrono::milliseconds(10 * (2 - r)));  // the last rank arrives first
      got[r] = {values[r], float(r)};
      replicas[r]->sum(got[r], "test sum");
    });
  for (std::thread& t : threads) t.join();
  for (int r = 0; r < 3; ++r) EXPECT_EQ(got[r], (std::vector<float>{0.0f, 3.0f})) << "replica " << r;
}

}  // namespace
}  // namespace coamd::test
