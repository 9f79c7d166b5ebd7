// Crash safety of `coamd train ae`, tested from outside through the CLI (issue 15): SIGKILL at
// random moments and during checkpoint writes never leaves a checkpoint that is not the previous
// or the new one, every checkpoint left loads, and resuming through all the kills ends bit for
// bit where an uninterrupted run of the same steps ends. A failed write (the atomic_file hook)
// keeps the previous checkpoint and reports the cause. And unreadable clips: a warning naming
// the file and a count in `eval ae`'s summary, an error with --strict.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <random>
#include <thread>

#include "io/atomic_file.h"
#include "io/safetensors.h"

extern char** environ;

namespace coamd::test {
namespace {

namespace fs = std::filesystem;
using clock_type = std::chrono::steady_clock;

const std::string kCli = std::string(COAMD_BINARY_DIR) + "/coamd";

// Starts the CLI with `args` (stdout and stderr to `log`), `extra_env` ("NAME=value") added.
pid_t spawn(const std::vector<std::string>& args, const std::string& log, const std::string& extra_env = "") {
  std::vector<char*> argv{const_cast<char*>(kCli.c_str())};
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  std::vector<char*> env;
  for (char** e = environ; *e != nullptr; ++e) env.push_back(*e);
  if (!extra_env.empty()) env.push_back(const_cast<char*>(extra_env.c_str()));
  env.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, kCli.c_str(), &actions, nullptr, argv.data(), env.data());
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) ADD_FAILURE() << "cannot start " << kCli << ": " << std::strerror(rc);
  return pid;
}

// The exit code, or 128 + the signal.
int wait_for(pid_t pid) {
  int status = 0;
  if (waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

int run(const std::vector<std::string>& args, const std::string& log, const std::string& extra_env = "") {
  return wait_for(spawn(args, log, extra_env));
}

std::vector<fs::path> temporaries_of(const fs::path& file) {
  std::vector<fs::path> found;
  const std::string prefix = file.filename().string() + ".tmp.";
  for (const auto& e : fs::directory_iterator(file.parent_path()))
    if (e.path().filename().string().rfind(prefix, 0) == 0) found.push_back(e.path());
  return found;
}

int64_t step_of(const io::Safetensors& f) { return std::stoll(f.meta("train.step")); }

// Every tensor bit for bit, and the training state.
void expect_same_state(const io::Safetensors& a, const io::Safetensors& b) {
  ASSERT_EQ(a.tensors().size(), b.tensors().size());
  for (const auto& [name, t] : a.tensors()) {
    const io::HostTensor& u = b.tensor(name);
    ASSERT_EQ(t.shape, u.shape) << name;
    ASSERT_EQ(t.i32, u.i32) << name;
    ASSERT_EQ(t.f32.size(), u.f32.size()) << name;
    EXPECT_EQ(std::memcmp(t.f32.data(), u.f32.data(), t.f32.size() * 4), 0) << "tensor " << name << " differs";
  }
  EXPECT_EQ(a.meta("train.step"), b.meta("train.step"));
  EXPECT_EQ(a.meta("train.rng"), b.meta("train.rng"));
}

class CrashSafety : public ::testing::Test {
 protected:
  static constexpr int kSteps = 50;

  static void SetUpTestSuite() {
    dir_ = fs::path(COAMD_BINARY_DIR) / "test-scratch" / ("crash-safety-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    data_ = (dir_ / "data").string();
    synth_rc_ = run({"synth", "--out", data_, "--clips", "8", "--seed", "5", "--max-frames", "80", "--threads", "2"},
                    (dir_ / "synth.log").string());
  }
  static void TearDownTestSuite() {
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }
  void SetUp() override {
    ASSERT_TRUE(fs::exists(kCli)) << kCli << " is not built (the coamd_cli target)";
    ASSERT_EQ(synth_rc_, 0) << "coamd synth failed: " << io::read_file((dir_ / "synth.log").string());
  }

  // The training command for `out`, resuming from it when it exists.
  static std::vector<std::string> train_args(const std::string& out, int steps, bool resume) {
    std::vector<std::string> args = {"train", "ae", "--data", data_, "--preset", "tiny", "--steps",
                                     std::to_string(steps), "--batch", "2", "--window", "16", "--warmup", "2",
                                     "--seed", "3", "--checkpoint-every", "1", "--log-every", "1000", "--out", out};
    if (resume) args.insert(args.end(), {"--resume", out});
    return args;
  }
  static std::string log(const std::string& name) { return (dir_ / (name + ".log")).string(); }

  static fs::path dir_;
  static std::string data_;
  static int synth_rc_;
};
fs::path CrashSafety::dir_;
std::string CrashSafety::data_;
int CrashSafety::synth_rc_ = -1;

TEST_F(CrashSafety, KilledTrainingAlwaysLeavesALoadableCheckpointAndResumesBitIdentically) {
  const std::string reference = (dir_ / "reference.safetensors").string();
  const auto t0 = clock_type::now();
  ASSERT_EQ(run(train_args(reference, kSteps, false), log("reference")), 0) << io::read_file(log("reference"));
  const double reference_s = std::chrono::duration<double>(clock_type::now() - t0).count();

  const fs::path ckpt = dir_ / "killed.safetensors";
  std::mt19937_64 rng(::testing::UnitTest::GetInstance()->random_seed());
  int64_t last_step = -1;
  int during_write = 0, finished = 0, none_yet = 0;
  std::string outcomes;  // one "<trial>:<moment>:<what was left>" per trial, printed at the end
  for (int trial = 0; trial < 20; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    const bool resume = fs::exists(ckpt);
    const pid_t pid = spawn(train_args(ckpt.string(), kSteps, resume), log("trial"));
    int rc = -1;  // set when the run ended before the kill
    auto running = [&] {
      int status = 0;
      if (rc == -1 && waitpid(pid, &status, WNOHANG) == pid)
        rc = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      return rc == -1;
    };
    // Waits until the k-th checkpoint write of this run has created its temporary (mid-write) or,
    // `completed`, has renamed it into place; at most a whole run's time.
    auto wait_for_write = [&](int k, bool completed) {
      const auto deadline = clock_type::now() + std::chrono::duration<double>(2 * reference_s);
      for (int seen = 0; seen < k && running() && clock_type::now() < deadline;) {
        if (temporaries_of(ckpt).empty()) {
          std::this_thread::sleep_for(std::chrono::microseconds(100));
          continue;
        }
        if (++seen == k && !completed) return;
        while (!temporaries_of(ckpt).empty() && running() && clock_type::now() < deadline)
          std::this_thread::sleep_for(std::chrono::microseconds(100));
      }
    };
    const int k = std::uniform_int_distribution<int>(1, 2)(rng);
    const char* moment = trial % 5 == 4 ? "start-up" : trial % 2 == 1 ? "mid-write" : "mid-step";
    if (trial % 5 == 4) {
      // Start-up: loading the data and the checkpoint, building the model.
      std::this_thread::sleep_for(std::chrono::duration<double>(std::uniform_real_distribution<double>(0, 1.5)(rng)));
    } else if (trial % 2 == 1) {
      wait_for_write(k, false);  // mid-write
    } else {
      // A random moment of the step after the k-th checkpoint.
      wait_for_write(k, true);
      const double step_s = reference_s / kSteps;
      std::this_thread::sleep_for(std::chrono::duration<double>(std::uniform_real_distribution<double>(0, step_s)(rng)));
    }
    if (running()) {
      ::kill(pid, SIGKILL);
      rc = wait_for(pid);
    }
    ASSERT_TRUE(rc == 128 + SIGKILL || rc == 0) << "exit " << rc << ": " << io::read_file(log("trial"));
    finished += rc == 0;
    // A temporary left behind means the kill came mid-write; the trainer does not sweep them, so
    // the test does (a fresh one marks the next trial's write).
    const auto temps = temporaries_of(ckpt);
    during_write += !temps.empty();
    for (const auto& t : temps) fs::remove(t);
    outcomes += " " + std::to_string(trial) + ":" + moment + ":" + (rc == 0 ? "ended" : "killed") +
                (temps.empty() ? "" : "+tmp") + ":";
    if (!fs::exists(ckpt)) {
      outcomes += "none";
      ++none_yet;
      ASSERT_EQ(last_step, -1) << "a checkpoint disappeared";
      continue;
    }
    io::Safetensors left;
    ASSERT_NO_THROW(left = io::read_safetensors(ckpt.string())) << "the checkpoint on disk does not load";
    const int64_t step = step_of(left);
    EXPECT_GE(step, std::max<int64_t>(last_step, 1)) << "older than the checkpoint before the kill";
    EXPECT_LE(step, kSteps);
    outcomes += "step" + std::to_string(step);
    last_step = step;
  }
  std::printf("[ crash    ] 20 kills: %d left a temporary (mid-write), %d before the first checkpoint, %d after "
              "the run ended; last checkpoint at step %lld of %d\n[ crash    ]%s\n",
              during_write, none_yet, finished, static_cast<long long>(last_step), kSteps, outcomes.c_str());
  EXPECT_GE(during_write, 3) << "too few kills landed mid-write to test them";
  ASSERT_EQ(run(train_args(ckpt.string(), kSteps, fs::exists(ckpt)), log("final")), 0) << io::read_file(log("final"));
  expect_same_state(io::read_safetensors(ckpt.string()), io::read_safetensors(reference));
}

TEST_F(CrashSafety, AFailedCheckpointWriteKeepsThePreviousOneAndReportsTheCause) {
  const fs::path ckpt = dir_ / "full-disk.safetensors";
  // The second atomic write of the run (step 2's checkpoint) fails as on a full disk.
  EXPECT_EQ(run(train_args(ckpt.string(), 4, false), log("full-disk"), "COAMD_TEST_FAIL_WRITE=2:ENOSPC"), 2);
  const std::string out = io::read_file(log("full-disk"));
  EXPECT_NE(out.find("I/O error"), std::string::npos) << out;
  EXPECT_NE(out.find("No space left on device"), std::string::npos) << out;
  EXPECT_NE(out.find(ckpt.string()), std::string::npos) << out;
  EXPECT_EQ(step_of(io::read_safetensors(ckpt.string())), 1);
  EXPECT_TRUE(temporaries_of(ckpt).empty());
}

TEST_F(CrashSafety, AnUnreadableClipIsNamedCountedAndFatalWithStrict) {
  const std::string reference = (dir_ / "small.safetensors").string();
  ASSERT_EQ(run(train_args(reference, 1, false), log("small")), 0) << io::read_file(log("small"));
  const std::string bad = (dir_ / "bad-data").string();
  fs::copy(data_, bad, fs::copy_options::recursive);
  const std::string clip = bad + "/new_joints/" + "000001.npy";
  ASSERT_TRUE(fs::exists(clip));
  io::write_file_atomic(clip, "\x93NUMPX corrupt header");
  const std::vector<std::string> eval = {"eval", "ae", "--data", bad, "--split", "train", "--ckpt", reference,
                                         "--limit", "10"};
  ASSERT_EQ(run(eval, log("eval")), 0) << io::read_file(log("eval"));
  std::string out = io::read_file(log("eval"));
  EXPECT_NE(out.find("warning: split 'train' of '" + bad + "': 1 unreadable item(s)"), std::string::npos) << out;
  EXPECT_NE(out.find(clip + "' is not a readable .npy file: bad magic"), std::string::npos) << out;
  EXPECT_NE(out.find("skipped 1 unreadable"), std::string::npos) << out;
  std::vector<std::string> strict = {"--strict"};
  strict.insert(strict.end(), eval.begin(), eval.end());
  EXPECT_EQ(run(strict, log("strict")), 2);
  out = io::read_file(log("strict"));
  EXPECT_NE(out.find("--strict"), std::string::npos) << out;
  EXPECT_NE(out.find(clip), std::string::npos) << out;
  // train loads through the same loader.
  EXPECT_EQ(run({"--strict", "train", "ae", "--data", bad, "--steps", "1", "--out", (dir_ / "x.safetensors").string()},
                log("strict-train")), 2);
  EXPECT_NE(io::read_file(log("strict-train")).find(clip), std::string::npos);
}

}  // namespace
}  // namespace coamd::test
