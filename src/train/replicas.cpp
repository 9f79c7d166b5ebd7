#include "train/replicas.h"

#include <algorithm>
#include <chrono>
#include <climits>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <mutex>
#include <thread>

#include "runtime/error.h"

#ifndef COAMD_MPI
#define COAMD_MPI 0  // the build defines it where MPI was found (CMake option COAMD_MPI)
#endif
#if COAMD_MPI
#define OMPI_SKIP_MPICXX 1  // the C API only: the deprecated C++ bindings need libmpi_cxx
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace coamd::train {
namespace {

using Clock = std::chrono::steady_clock;

Clock::time_point deadline_after(double seconds) {
  return Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
}

std::string stalled_message(const std::string& what, int rank, int count, double seconds) {
  char text[160];
  std::snprintf(text, sizeof text, ": replica %d of %d waited %.1f s for the others", rank, count, seconds);
  return what + text +
         "; one of them has stopped (exited, crashed or stalled), so this one stops too (--peer-timeout sets the wait)";
}

#if COAMD_MPI
class MpiReplicas final : public Replicas {
 public:
  explicit MpiReplicas(double timeout) : timeout_(timeout) {
    require(timeout > 0, "MPI: the peer timeout must be positive");
    int initialized = 0;
    MPI_Initialized(&initialized);
    require(!initialized, "MPI: this process has already joined its job (one join_mpi per process)");
    check(MPI_Init(nullptr, nullptr), "MPI_Init");
    // Errors come back as codes (thrown as coamd::Error) instead of MPI ending the job.
    check(MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN), "MPI_Comm_set_errhandler");
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &count_);
  }
  ~MpiReplicas() override {
    // MPI_Finalize waits for every rank; after a failed collective, or while an error leaves this
    // rank, it could wait forever: exiting without it makes the launcher end the whole job.
    if (!broken_ && std::uncaught_exceptions() == 0) MPI_Finalize();
  }
  int rank() const override { return rank_; }
  int count() const override { return count_; }

  void sum(std::vector<float>& values, const std::string& what) override {
    require(!broken_, what + ": an earlier collective of this MPI job failed");
    if (count_ == 1) return;
    require(values.size() <= size_t(INT_MAX), what + ": " + std::to_string(values.size()) +
                                                  " values are more than one MPI call sums");
    broken_ = true;  // until the sum completes
    MPI_Request request;
    check(MPI_Iallreduce(MPI_IN_PLACE, values.data(), static_cast<int>(values.size()), MPI_FLOAT, MPI_SUM,
                         MPI_COMM_WORLD, &request),
          what + ": MPI_Iallreduce");
    // Polled: MPI_Test drives the transfer. Yielding keeps a rank that waits for a slower one
    // from taking the cores of that rank's device threads; after a second it polls every ms.
    const auto start = Clock::now(), deadline = deadline_after(timeout_), relaxed = deadline_after(1.0);
    for (int done = 0;;) {
      check(MPI_Test(&request, &done, MPI_STATUS_IGNORE), what + ": MPI_Test");
      if (done) break;
      const auto now = Clock::now();
      if (now > deadline)
        fail(Status::io_error, stalled_message(what, rank_, count_, std::chrono::duration<double>(now - start).count()));
      if (now < relaxed)
        std::this_thread::yield();
      else
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    broken_ = false;
  }

 private:
  static void check(int code, const std::string& what) {
    if (code == MPI_SUCCESS) return;
    char text[MPI_MAX_ERROR_STRING];
    int length = 0;
    MPI_Error_string(code, text, &length);
    fail(Status::io_error, what + " failed: " + std::string(text, length));
  }
  double timeout_;
  int rank_ = 0, count_ = 1;
  bool broken_ = false;
};
#endif

// The replicas of one process: the last to arrive at a sum adds every replica's values in rank
// order (the same bits whatever the arrival order) and hands the result to all.
struct LocalGroup {
  explicit LocalGroup(int count, double timeout) : count(count), timeout(timeout), slots(count) {}
  const int count;
  const double timeout;
  std::mutex mutex;
  std::condition_variable done;
  std::vector<std::vector<float>*> slots;
  int arrived = 0;
  uint64_t generation = 0;
  bool broken = false;
  std::vector<float> total;
};

class LocalReplica final : public Replicas {
 public:
  LocalReplica(std::shared_ptr<LocalGroup> group, int rank) : group_(std::move(group)), rank_(rank) {}
  int rank() const override { return rank_; }
  int count() const override { return group_->count; }
  // This replica has failed: the others stop at their next sum instead of waiting it out.
  void abandon() {
    std::lock_guard<std::mutex> lock(group_->mutex);
    group_->broken = true;
    group_->done.notify_all();
  }

  void sum(std::vector<float>& values, const std::string& what) override {
    LocalGroup& g = *group_;
    std::unique_lock<std::mutex> lock(g.mutex);
    if (g.broken) fail(Status::io_error, abandoned_message(what));
    g.slots[rank_] = &values;
    const uint64_t generation = g.generation;
    if (++g.arrived < g.count) {
      const auto start = Clock::now();
      if (!g.done.wait_until(lock, deadline_after(g.timeout), [&] { return g.generation != generation || g.broken; })) {
        g.broken = true;
        g.done.notify_all();
        fail(Status::io_error, stalled_message(what, rank_, g.count,
                                               std::chrono::duration<double>(Clock::now() - start).count()));
      }
      if (g.generation == generation) fail(Status::io_error, abandoned_message(what));  // the sum did not happen
      return;
    }
    for (const std::vector<float>* slot : g.slots)
      if (slot->size() != values.size()) {
        g.broken = true;
        g.done.notify_all();
        fail(Status::internal, what + ": the replicas sum different lengths");
      }
    g.total = *g.slots[0];
    for (int r = 1; r < g.count; ++r)
      for (size_t i = 0; i < g.total.size(); ++i) g.total[i] += (*g.slots[r])[i];
    for (std::vector<float>* slot : g.slots) *slot = g.total;
    g.arrived = 0;
    ++g.generation;
    g.done.notify_all();
  }

 private:
  std::string abandoned_message(const std::string& what) const {
    return what + ": replica " + std::to_string(rank_) + " of " + std::to_string(group_->count) +
           " stops: another replica failed";
  }
  std::shared_ptr<LocalGroup> group_;
  int rank_;
};

}  // namespace

Shard batch_shard(const Replicas* replicas, int batch, const std::string& name) {
  const int count = replicas ? replicas->count() : 1;
  require(batch > 0 && batch % count == 0,
          name + ": the global batch (" + std::to_string(batch) + ") must be a positive multiple of the " +
              std::to_string(count) + " replicas: each computes an equal share of every batch");
  const int size = batch / count;
  return {size * (replicas ? replicas->rank() : 0), size};
}

std::vector<float> all_gather(Replicas& replicas, const std::vector<float>& mine, const std::string& what) {
  std::vector<float> all(mine.size() * size_t(replicas.count()), 0.0f);
  std::copy(mine.begin(), mine.end(), all.begin() + mine.size() * size_t(replicas.rank()));
  replicas.sum(all, what);
  return all;
}

void gather_rows(Context& ctx, Replicas& replicas, const std::vector<Tensor>& mine, const std::vector<Tensor>& whole,
                 const std::string& what) {
  require(mine.size() == whole.size(), what + ": gathering " + std::to_string(mine.size()) + " tensors into " +
                                           std::to_string(whole.size()));
  std::vector<float> host;
  for (size_t k = 0; k < mine.size(); ++k) {
    require(whole[k].numel() == mine[k].numel() * replicas.count(),
            what + ": '" + whole[k].name + "' " + shape_string(whole[k].shape) + " cannot hold " +
                std::to_string(replicas.count()) + " replicas' '" + mine[k].name + "' " + shape_string(mine[k].shape));
    const std::vector<float> v = download(ctx, mine[k]);
    host.insert(host.end(), v.begin(), v.end());
  }
  const std::vector<float> all = all_gather(replicas, host, what);
  size_t at = 0;  // mine[k]'s place in each replica's block
  for (size_t k = 0; k < mine.size(); ++k) {
    const size_t n = size_t(mine[k].numel());
    std::vector<float> stacked(n * replicas.count());
    for (int r = 0; r < replicas.count(); ++r)
      std::copy_n(all.begin() + r * host.size() + at, n, stacked.begin() + r * n);
    upload(ctx, whole[k], stacked);
    at += n;
  }
}

bool launched_by_mpi() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"})
    if (std::getenv(name)) return true;
  return false;
}

bool mpi_available() { return COAMD_MPI != 0; }

std::unique_ptr<Replicas> join_mpi(double peer_timeout_seconds) {
#if COAMD_MPI
  return std::make_unique<MpiReplicas>(peer_timeout_seconds);
#else
  (void)peer_timeout_seconds;
  fail(Status::invalid_argument,
       "this coamd was built without MPI (COAMD_MPI off), so it cannot train as one rank of an MPI job: "
       "install libopenmpi-dev and rebuild, or run it without mpirun");
#endif
}

std::vector<std::unique_ptr<Replicas>> local_replicas(int count, double peer_timeout_seconds) {
  require(count >= 1, "replicas: the count must be positive");
  require(peer_timeout_seconds > 0, "replicas: the peer timeout must be positive");
  auto group = std::make_shared<LocalGroup>(count, peer_timeout_seconds);
  std::vector<std::unique_ptr<Replicas>> out;
  for (int r = 0; r < count; ++r) out.push_back(std::make_unique<LocalReplica>(group, r));
  return out;
}

std::vector<std::exception_ptr> run_local_replicas(const std::vector<std::string>& devices, double peer_timeout_seconds,
                                                   const std::function<void(Replicas&, Context&)>& body) {
  const int count = static_cast<int>(devices.size());
  require(count >= 1 && peer_timeout_seconds > 0, "replicas: at least one device and a positive peer timeout");
  auto group = std::make_shared<LocalGroup>(count, peer_timeout_seconds);
  std::vector<LocalReplica> replicas;
  for (int r = 0; r < count; ++r) replicas.emplace_back(group, r);
  std::vector<std::unique_ptr<Context>> contexts;
  for (const std::string& device : devices) contexts.push_back(std::make_unique<Context>(ContextOptions{device, false}));
  std::vector<std::exception_ptr> errors(count);
  std::vector<std::thread> threads;
  for (int r = 0; r < count; ++r)
    threads.emplace_back([&, r] {
      try {
        body(replicas[r], *contexts[r]);
      } catch (...) {
        errors[r] = std::current_exception();
        replicas[r].abandon();
      }
    });
  for (std::thread& t : threads) t.join();
  return errors;
}

}  // namespace coamd::train
