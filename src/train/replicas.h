// Data-parallel training (issue 17): the replicas of one run, each with its own OpenCL context and
// its own copy of the network, each computing the gradient of its shard of every global batch.
// The training loop (train/loop.h) sums the replicas' flat gradients once per step through
// Replicas::sum, so that every replica applies the same AdamW step to the same parameters.
//
// Two kinds: the ranks of an MPI job (`mpirun -np N coamd train ...`, MPI_Iallreduce on the host
// copies, polled against a deadline so that a dead or stalled rank makes the others fail instead
// of hanging), and the threads of one process, one OpenCL context each (several devices of one
// machine without MPI). Both give every replica bit-identical sums, in an order fixed by the rank
// count, so a run is reproducible for a given count; against one process with the whole batch the
// parameters agree to fp32 rounding (docs/scale-out.md states the measured tolerance).
#pragma once

#include <cstddef>
#include <exception>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "runtime/context.h"

namespace coamd::train {

class Replicas {
 public:
  virtual ~Replicas() = default;
  virtual int rank() const = 0;   // 0 writes checkpoints and logs
  virtual int count() const = 0;
  // Sums `values` (the same length on every replica) elementwise over the replicas, in place;
  // every replica gets the same bits. Status::io_error naming `what` when a replica does not take
  // part within the timeout; the replicas are unusable after that.
  virtual void sum(std::vector<float>& values, const std::string& what) = 0;
};

// Every replica's `mine` (the same length on each) end to end in rank order, on every replica: one
// sum of zero-padded slices (Replicas::sum, with its timeout), exact since each element is one
// replica's value plus zeros (a -0 arrives as +0). For the small per-step exchanges of a loss over
// the whole batch (the recognizer's embeddings), where the padding's bytes do not matter.
std::vector<float> all_gather(Replicas& replicas, const std::vector<float>& mine, const std::string& what);

// Every replica's tensors mine[k] (the same shapes on each) stacked in rank order along the first
// dimension into whole[k] (replicas x mine[k]'s rows), on every replica: one all_gather of their
// host copies (blocking reads and writes). Status::invalid_argument when the sizes do not agree.
void gather_rows(Context& ctx, Replicas& replicas, const std::vector<Tensor>& mine, const std::vector<Tensor>& whole,
                 const std::string& what);

// The samples [first, first + size) of a global batch that one replica computes.
struct Shard {
  int first = 0;
  int size = 0;
  // Its samples' part of a whole batch's values, `per_sample` values each, into `out`.
  template <class T>
  void take(const std::vector<T>& whole, size_t per_sample, std::vector<T>& out) const {
    out.assign(whole.begin() + size_t(first) * per_sample, whole.begin() + size_t(first + size) * per_sample);
  }
};
// Replica `replicas`'s shard of a global batch of `batch` samples (no replicas: all of it).
// Status::invalid_argument prefixed by `name` unless the replica count divides the batch.
Shard batch_shard(const Replicas* replicas, int batch, const std::string& name);

// The default wait for a peer in a collective: long enough for the slowest first step (kernel
// builds on PoCL) of the largest preset, short against a lost day.
constexpr double kDefaultPeerTimeoutSeconds = 600;

// True when this process was started by an MPI launcher (mpirun, srun): its environment names a
// rank. Such a process must train as one rank of the job, or fail.
bool launched_by_mpi();
// Joins the MPI job this process belongs to (MPI_Init; MPI_Finalize when the object is destroyed,
// unless a collective failed or an exception is unwinding: then the launcher is left to end the
// job, which it does when this process exits non-zero). Status::invalid_argument when this
// library was built without MPI (COAMD_MPI off). One per process.
std::unique_ptr<Replicas> join_mpi(double peer_timeout_seconds = kDefaultPeerTimeoutSeconds);
// Whether this library was built with MPI.
bool mpi_available();

// `count` replicas inside this process, one per thread that trains: element r is rank r.
// Each sum waits at most `peer_timeout_seconds` for the others.
std::vector<std::unique_ptr<Replicas>> local_replicas(int count,
                                                      double peer_timeout_seconds = kDefaultPeerTimeoutSeconds);
// Runs `body` as each of devices.size() local replicas: a thread each, on its own context of that
// device (ContextOptions::device; made one after another first, since the OpenCL platform's first
// initialisation is not safe to race). A replica whose body throws stops the others at their next
// sum (io_error "another replica failed"). Returns when all have ended: their errors by rank, null
// where a replica ended normally.
std::vector<std::exception_ptr> run_local_replicas(const std::vector<std::string>& devices, double peer_timeout_seconds,
                                                   const std::function<void(Replicas&, Context&)>& body);

}  // namespace coamd::train
