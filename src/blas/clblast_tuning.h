// CLBlast tuning: the single-precision kernel parameters CLBlast's GEMM uses on a device, set with
// clblast::OverrideParameters. Parameters come from a table compiled into the library (measured by
// `coamd tune-gemm` on the devices listed in clblast_tuning.cpp) or from a file the tuner wrote,
// named by COAMD_CLBLAST_TUNING. Entries are matched by device name and driver version, because a
// different device or compiler can make the measured best set a poor one.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "blas/gemm.h"
#include "runtime/context.h"

namespace coamd {

// One CLBlast kernel's complete parameter set by CLBlast's names, e.g. "MWG" -> 64.
using ClblastParameters = std::map<std::string, size_t>;

struct ClblastTuning {
  std::string device;  // CL_DEVICE_NAME
  std::string driver;  // CL_DRIVER_VERSION
  // "Xgemm", "XgemmDirect", "GemmRoutine", "Copy", "Pad", "Transpose", "Padtranspose": each a
  // complete set (OverrideParameters rejects partial ones).
  std::map<std::string, ClblastParameters> kernels;
};

// CLBlast's name of a StatusCode value, e.g. -2046 -> "kInvalidLocalMemUsage".
std::string clblast_status_name(int status);

// Before the first CLBlast GEMM on ctx's device, once per device and process: applies the entry
// for the device from the file COAMD_CLBLAST_TUNING names when it has one, else the shipped
// entry; a device in neither keeps CLBlast's own database. Failures throw and leave the device
// unmarked, so the next GEMM reports them again.
void ensure_clblast_tuning(Context& ctx);

// What ensure_clblast_tuning applies: the entry for ctx's device and driver in `file` (a file
// tune-gemm wrote; "" for none) when it has one, else the shipped entry, else nothing. `source`
// names where it came from. A bad file throws (Status::io_error, format_error) naming it.
struct ChosenClblastTuning {
  ClblastTuning tuning;
  std::string source;
};
std::optional<ChosenClblastTuning> choose_clblast_tuning(const Context& ctx, const std::string& file);

// The parameters CLBlast held for ctx's device before coamd overrode any (its database), for
// every kernel of clblast_gemm_kernels(); calls ensure_clblast_tuning first.
ClblastTuning clblast_database_tuning(Context& ctx);

// Kernels a tuning may set: the ones CLBlast's GEMM routines compile.
const std::vector<std::string>& clblast_gemm_kernels();

// The parameters CLBlast uses now for `kernel` on ctx's device.
ClblastParameters current_clblast_parameters(const Context& ctx, const std::string& kernel);

// Why `p` is not a valid set for `kernel` (CLBlast's tuner constraints, the device's work-group
// and local memory limits), or "" when it is. Names are not checked here.
std::string clblast_constraint_violation(const std::string& kernel, const ClblastParameters& p,
                                         const DeviceInfo& device);

// A random set of CLBlast's tuner grid for "Xgemm" or "XgemmDirect" that passes
// clblast_constraint_violation; with `around`, that set with one or two parameters redrawn.
ClblastParameters sample_clblast_parameters(const std::string& kernel, const DeviceInfo& device,
                                            uint64_t seed, const ClblastParameters* around = nullptr);

// Checks every kernel of `tuning` (known kernel, exactly CLBlast's parameter names, constraints)
// and overrides it on ctx's device. `source` (a file, "shipped table") is named in errors, which
// are Status::invalid_argument, or Status::opencl_error carrying CLBlast's status name.
void apply_clblast_tuning(const Context& ctx, const ClblastTuning& tuning,
                          const std::string& source);

// The entries compiled into the library.
const std::vector<ClblastTuning>& shipped_clblast_tunings();

// The entry of `entries` for ctx's device and driver, or nullptr.
const ClblastTuning* find_clblast_tuning(const std::vector<ClblastTuning>& entries,
                                         const Context& ctx);

// The file format: {"format": "coamd-clblast-tuning", "version": 1, "entries": [{"device",
// "driver", "kernels": {kernel: {parameter: value}}, "measurements": [...]}]}. Reading throws
// Status::io_error or Status::format_error naming the file.
std::vector<ClblastTuning> read_clblast_tuning_file(const std::string& path);

struct TuneShape {
  size_t m = 0, n = 0, k = 0;
  Trans trans_a = Trans::no, trans_b = Trans::yes;  // the linear layer's forward, A W^T
};

// "MxNxK" or "MxNxK:TT" with N/T for op(A), op(B) (default NT).
TuneShape parse_tune_shape(const std::string& text);
std::string tune_shape_name(const TuneShape& s);

struct TuneGemmOptions {
  std::vector<TuneShape> shapes = {{6272, 1024, 1024}, {49, 512, 1536}, {1024, 1024, 1024}};
  double budget_s = 300;  // wall time of the search, compilation included
  uint64_t seed = 1;      // of the candidate sampling
};

struct TunedShapeTiming {
  TuneShape shape;
  bool direct = false;  // served by XgemmDirect (below XGEMM_MIN_INDIRECT_SIZE^3)
  double database_gflops = 0;  // CLBlast's own parameters
  double tuned_gflops = 0;
};

struct TuneGemmReport {
  ClblastTuning tuning;  // the best set per kernel, complete
  std::vector<TunedShapeTiming> shapes;
  int tried = 0;    // candidates timed
  int skipped = 0;  // candidates CLBlast refused (each logged with its status)
  double seconds = 0;
};

// Searches Xgemm's parameters at the shapes CLBlast serves with Xgemm and XgemmDirect's at the
// ones it serves directly (each kernel gets a share of the budget in proportion to its shapes),
// each candidate timed through clblast::Gemm on ctx: CLBlast's database set and the active set
// (both whatever the budget), a fixed list of sets spanning the main trade-offs, then a seeded
// mix of random valid sets and neighbours of the best. No candidate starts after its share of
// the budget, so the run ends within one candidate's time of it. XGEMM_MIN_INDIRECT_SIZE (which
// kernel serves a shape) is kept. Progress goes to `log` when non-null. The parameters active
// before the call are restored at the end.
TuneGemmReport tune_gemm(Context& ctx, const TuneGemmOptions& options, std::ostream* log);

// Adds the report's entry to `path` (replacing the entry of the same device and driver, keeping
// the others) and writes it atomically.
void write_clblast_tuning_file(const std::string& path, const TuneGemmReport& report);

}  // namespace coamd
