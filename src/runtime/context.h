// One OpenCL context and one in-order queue per device handle; programs are built lazily from the
// embedded kernels/ sources (with kernels/common.clh prepended) and cached for the handle's life.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "runtime/device.h"
#include "runtime/error.h"
#include "runtime/tensor.h"

namespace coamd {

struct ContextOptions {
  std::string device;      // index or name substring; empty: COAMD_DEVICE, then the default
  bool profiling = false;  // record an event per kernel (also on with COAMD_PROFILE=1)
};

struct KernelTiming {
  std::string name;
  double milliseconds;
};

// Where a context's start-up time went (issue 5: cold and warm start of a command). Times are
// seconds since the context's construction began.
struct StartupStats {
  double context_seconds = 0;       // device selection, clCreateContext, queue
  int programs_built = 0;           // programs compiled (or loaded from PoCL's cache) so far
  double build_seconds = 0;         // total time in clBuildProgram
  double first_launch_seconds = -1;  // when the first kernel was enqueued; -1: none yet
};

// A 1-D or 2-D launch shape. local = 0 lets the launcher pick; global is padded up to a multiple
// of local (PoCL 3 has no non-uniform work-groups), so kernels must bound-check their ids.
struct Range {
  size_t global[2] = {1, 1};
  size_t local[2] = {0, 0};
  int dims = 1;
  static Range linear(size_t n, size_t local = 0) {
    Range r;
    r.global[0] = n;
    r.local[0] = local;
    return r;
  }
  static Range grid(size_t n0, size_t n1, size_t l0 = 0, size_t l1 = 0) {
    Range r;
    r.global[0] = n0;
    r.global[1] = n1;
    r.local[0] = l0;
    r.local[1] = l1;
    r.dims = 2;
    return r;
  }
};

class Context {
 public:
  explicit Context(const ContextOptions& options = {});
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;
  ~Context();

  const DeviceInfo& info() const { return info_; }
  cl::Context& cl_context() { return context_; }
  cl::CommandQueue& queue() { return queue_; }
  const cl::Device& device() const { return info_.device; }

  // The kernel `name` of kernels/<program>.cl, building the program on first use. A failed build
  // is Status::build_error with the program, the kernel and the full build log. Kernel files in
  // the directory COAMD_KERNEL_DIR (read when the context is made) replace the embedded ones.
  cl::Kernel& kernel(const std::string& program, const std::string& name);

  // Builds a program from a source string (tests, user extensions); common.clh is prepended.
  cl::Program build_program(const std::string& label, const std::string& source);

  // Sets the arguments and enqueues. Tensors expand to (buffer, offset); int/unsigned/float/
  // int64_t/uint64_t map to the OpenCL scalar of the same size.
  template <class... Args>
  void launch(const std::string& program, const std::string& name, const Range& range,
              const Args&... args) {
    cl::Kernel& k = kernel(program, name);
    cl_uint index = 0;
    (set_arg(k, index, name, args), ...);
    enqueue(k, program + "." + name, range);
  }
  void enqueue(cl::Kernel& kernel, const std::string& label, const Range& range);

  void finish();
  uint64_t launch_count() const { return launch_count_; }
  // Floating-point operations of the GEMMs issued so far (2 m n k per product, either backend): what
  // benchmarks divide by the wall time to set a rate beside the machine's FMA ceiling.
  void count_gemm_flops(uint64_t flops) { gemm_flop_count_ += flops; }
  uint64_t gemm_flop_count() const { return gemm_flop_count_; }
  const StartupStats& startup() const { return startup_; }

  // Profiling: each launch (and each GEMM) is recorded as an event when profiling is on.
  bool profiling() const { return profiling_; }
  void record_event(const std::string& label, const cl::Event& event);
  // Waits, then returns and clears the timings recorded so far.
  std::vector<KernelTiming> take_timings();

 private:
  void set_arg(cl::Kernel& k, cl_uint& index, const std::string& kernel_name, const Tensor& t);
  template <class T>
  void set_arg(cl::Kernel& k, cl_uint& index, const std::string& kernel_name, const T& value) {
    static_assert(std::is_arithmetic<T>::value, "kernel arguments are tensors or scalars");
    static_assert(sizeof(T) == 4 || sizeof(T) == 8, "kernel scalars are 32 or 64 bit");
    check_cl(k.setArg(index, value), "clSetKernelArg",
             kernel_name + " argument " + std::to_string(index));
    ++index;
  }

  std::chrono::steady_clock::time_point created_;  // first: device selection counts as start-up
  DeviceInfo info_;
  cl::Context context_;
  cl::CommandQueue queue_;
  std::string build_options_;
  std::string kernel_dir_;  // COAMD_KERNEL_DIR: kernel files there replace the embedded ones
  std::map<std::string, cl::Program> programs_;
  std::map<std::string, cl::Kernel> kernels_;
  std::map<std::string, size_t> kernel_max_local_;
  bool profiling_ = false;
  std::vector<std::pair<std::string, cl::Event>> events_;
  uint64_t launch_count_ = 0;
  uint64_t gemm_flop_count_ = 0;
  StartupStats startup_;
};

}  // namespace coamd
