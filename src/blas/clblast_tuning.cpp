#include "blas/clblast_tuning.h"

#include <clblast.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <unordered_map>

#include "blas/clblast_tuning_file.h"
#include "io/atomic_file.h"

namespace coamd {
namespace {

using nlohmann::json;

// --- the shipped table -----------------------------------------------------------------------------
// PoCL 3.1 on the development machine's Xeon (AVX-512, 2 cores), measured with `coamd tune-gemm
// --budget-s 300` at 1024x1024x1024 and 49x512x1536 (A W^T) while other jobs loaded the machine:
// Xgemm 2.2 -> 4.8 GFLOP/s at 1024^3, XgemmDirect 2.7 -> 22.5 GFLOP/s at 49x512x1536 (larger
// per-work-item tiles with 8-wide vectors win; local memory off for Xgemm). The tuned
// XgemmDirect then beat the tuned Xgemm at 1024^3 too (9.3 and 10.7 against 5.6 and 6.1 GFLOP/s,
// alternating runs) and at 6272x1024x1024, so XGEMM_MIN_INDIRECT_SIZE = 2048 sends every shape up
// to the largest measured one to it. The packed CPU kernel remains far faster on this device.
const std::vector<ClblastTuning> kShipped = {
    {"pthread-skylake-avx512-Intel(R) Xeon(R) Processor",
     "3.1+debian",
     {{"Xgemm",
       {{"GEMMK", 0}, {"MWG", 128}, {"NWG", 128}, {"KWG", 16}, {"MDIMC", 16}, {"NDIMC", 16},
        {"MDIMA", 16}, {"NDIMB", 16}, {"KWI", 2}, {"VWM", 8}, {"VWN", 8}, {"STRM", 0}, {"STRN", 0},
        {"SA", 0}, {"SB", 0}, {"KREG", 1}}},
      {"XgemmDirect",
       {{"WGD", 64}, {"MDIMCD", 8}, {"NDIMCD", 8}, {"MDIMAD", 8}, {"NDIMBD", 8}, {"KWID", 2},
        {"VWMD", 8}, {"VWND", 8}, {"PADA", 1}, {"PADB", 1}}},
      {"GemmRoutine", {{"XGEMM_MIN_INDIRECT_SIZE", 2048}}}}},
};

// --- status names and parameter checks ------------------------------------------------------------

struct StatusName {
  clblast::StatusCode code;
  const char* name;
};

#define COAMD_STATUS(x) {clblast::StatusCode::x, #x}
const StatusName kStatusNames[] = {
    COAMD_STATUS(kSuccess), COAMD_STATUS(kOpenCLCompilerNotAvailable),
    COAMD_STATUS(kTempBufferAllocFailure), COAMD_STATUS(kOpenCLOutOfResources),
    COAMD_STATUS(kOpenCLOutOfHostMemory), COAMD_STATUS(kOpenCLBuildProgramFailure),
    COAMD_STATUS(kInvalidValue), COAMD_STATUS(kInvalidCommandQueue),
    COAMD_STATUS(kInvalidMemObject), COAMD_STATUS(kInvalidBinary),
    COAMD_STATUS(kInvalidBuildOptions), COAMD_STATUS(kInvalidProgram),
    COAMD_STATUS(kInvalidProgramExecutable), COAMD_STATUS(kInvalidKernelName),
    COAMD_STATUS(kInvalidKernelDefinition), COAMD_STATUS(kInvalidKernel),
    COAMD_STATUS(kInvalidArgIndex), COAMD_STATUS(kInvalidArgValue),
    COAMD_STATUS(kInvalidArgSize), COAMD_STATUS(kInvalidKernelArgs),
    COAMD_STATUS(kInvalidLocalNumDimensions), COAMD_STATUS(kInvalidLocalThreadsTotal),
    COAMD_STATUS(kInvalidLocalThreadsDim), COAMD_STATUS(kInvalidGlobalOffset),
    COAMD_STATUS(kInvalidEventWaitList), COAMD_STATUS(kInvalidEvent),
    COAMD_STATUS(kInvalidOperation), COAMD_STATUS(kInvalidBufferSize),
    COAMD_STATUS(kInvalidGlobalWorkSize), COAMD_STATUS(kNotImplemented),
    COAMD_STATUS(kInvalidMatrixA), COAMD_STATUS(kInvalidMatrixB),
    COAMD_STATUS(kInvalidMatrixC), COAMD_STATUS(kInvalidVectorX),
    COAMD_STATUS(kInvalidVectorY), COAMD_STATUS(kInvalidDimension),
    COAMD_STATUS(kInvalidLeadDimA), COAMD_STATUS(kInvalidLeadDimB),
    COAMD_STATUS(kInvalidLeadDimC), COAMD_STATUS(kInvalidIncrementX),
    COAMD_STATUS(kInvalidIncrementY), COAMD_STATUS(kInsufficientMemoryA),
    COAMD_STATUS(kInsufficientMemoryB), COAMD_STATUS(kInsufficientMemoryC),
    COAMD_STATUS(kInsufficientMemoryX), COAMD_STATUS(kInsufficientMemoryY),
    COAMD_STATUS(kInsufficientMemoryTemp), COAMD_STATUS(kInvalidBatchCount),
    COAMD_STATUS(kInvalidOverrideKernel), COAMD_STATUS(kMissingOverrideParameter),
    COAMD_STATUS(kInvalidLocalMemUsage), COAMD_STATUS(kNoHalfPrecision),
    COAMD_STATUS(kNoDoublePrecision), COAMD_STATUS(kInvalidVectorScalar),
    COAMD_STATUS(kInsufficientMemoryScalar), COAMD_STATUS(kDatabaseError),
    COAMD_STATUS(kUnknownError), COAMD_STATUS(kUnexpectedError),
};
#undef COAMD_STATUS

[[noreturn]] void fail_status(clblast::StatusCode status, const std::string& call,
                              const std::string& what) {
  fail(Status::opencl_error,
       call + " failed with " + clblast_status_name(static_cast<int>(status)) + ": " + what);
}

std::string join_names(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

std::string describe(const ClblastParameters& p) {
  std::string out;
  for (const auto& [name, value] : p) out += (out.empty() ? "" : " ") + name + "=" + std::to_string(value);
  return out;
}

bool is_multiple(size_t x, size_t of) { return of != 0 && x % of == 0; }

// Parameters that are switches (0 or 1); every other one is a size or a count and must be >= 1.
const std::set<std::string> kSwitches = {"GEMMK", "STRM", "STRN", "SA", "SB", "PADA", "PADB",
                                         "TRA_PAD", "TRA_SHUFFLE", "PADTRA_PAD"};

// A rule of CLBlast's tuner (src/tuning/kernels/xgemm*.hpp): x is a multiple of y * z / w.
struct Rule {
  const char *x, *y, *z, *w;
};

std::string check_rules(const ClblastParameters& p, std::initializer_list<Rule> rules) {
  auto v = [&](const char* name) { return name == nullptr ? size_t{1} : p.at(name); };
  for (const Rule& r : rules) {
    const size_t of = v(r.y) * v(r.z) / v(r.w);
    if (!is_multiple(v(r.x), of)) {
      std::string expr = r.y;
      if (r.z != nullptr) expr += std::string("*") + r.z;
      if (r.w != nullptr) expr += std::string("/") + r.w;
      return std::string(r.x) + "=" + std::to_string(v(r.x)) + " is not a multiple of " + expr +
             "=" + std::to_string(of);
    }
  }
  return "";
}

std::string check_device_limits(size_t threads, uint64_t local_bytes, const DeviceInfo& device) {
  if (threads > device.max_work_group_size)
    return "a work-group of " + std::to_string(threads) + " work-items exceeds the device's " +
           std::to_string(device.max_work_group_size);
  if (local_bytes > device.local_memory)
    return std::to_string(local_bytes) + " bytes of local memory exceed the device's " +
           std::to_string(device.local_memory);
  return "";
}

// --- per-device state --------------------------------------------------------------------------

struct DeviceState {
  ClblastTuning database;  // CLBlast's parameters before coamd overrode any
  bool applied = false;
};

std::mutex& state_mutex() {
  static std::mutex m;
  return m;
}

// Creating the state captures CLBlast's database, so call it before the first override.
DeviceState& device_state(const Context& ctx) {
  static std::map<cl_device_id, DeviceState> states;
  auto [it, created] = states.try_emplace(ctx.device()());
  if (created) {
    it->second.database.device = ctx.info().name;
    it->second.database.driver = ctx.info().driver_version;
    for (const std::string& kernel : clblast_gemm_kernels())
      it->second.database.kernels[kernel] = current_clblast_parameters(ctx, kernel);
  }
  return it->second;
}

void ensure_locked(Context& ctx) {
  DeviceState& state = device_state(ctx);
  if (state.applied) return;
  const char* env = std::getenv("COAMD_CLBLAST_TUNING");
  try {
    const auto chosen = choose_clblast_tuning(ctx, env != nullptr ? env : "");
    if (chosen) apply_clblast_tuning(ctx, chosen->tuning, chosen->source);
  } catch (const Error& e) {
    // The GEMM that got here is far from the setting: name it.
    if (env == nullptr || *env == '\0') throw;
    fail(e.status(), std::string("COAMD_CLBLAST_TUNING: ") + e.what());
  }
  state.applied = true;
}

// --- JSON ------------------------------------------------------------------------------------------

json entry_json(const ClblastTuning& t) {
  json kernels = json::object();
  for (const auto& [kernel, params] : t.kernels) kernels[kernel] = params;
  return json{{"device", t.device}, {"driver", t.driver}, {"kernels", kernels}};
}

// --- the tuner --------------------------------------------------------------------------------------

// Values CLBlast's tuner explores (its V=2 and V=12 sets for Xgemm, V=2 for XgemmDirect).
using Grid = std::map<std::string, std::vector<size_t>>;

const Grid& xgemm_grid(size_t gemmk) {
  static const Grid k0 = {{"GEMMK", {0}},          {"MWG", {16, 32, 64, 128}},
                          {"NWG", {16, 32, 64, 128}}, {"KWG", {16, 32}},
                          {"MDIMC", {8, 16, 32}},     {"NDIMC", {8, 16, 32}},
                          {"MDIMA", {8, 16, 32}},     {"NDIMB", {8, 16, 32}},
                          {"KWI", {2}},               {"VWM", {1, 2, 4, 8}},
                          {"VWN", {1, 2, 4, 8}},      {"STRM", {0, 1}},
                          {"STRN", {0, 1}},           {"SA", {0, 1}},
                          {"SB", {0, 1}},             {"KREG", {1}}};
  static const Grid k1 = {{"GEMMK", {1}},
                          {"MWG", {8, 16, 32, 64, 128}},
                          {"NWG", {8, 16, 32, 64, 128}},
                          {"KWG", {1}},
                          {"MDIMC", {2, 4, 8, 16, 32}},
                          {"NDIMC", {2, 4, 8, 16, 32}},
                          {"MDIMA", {2, 4, 8, 16, 32}},
                          {"NDIMB", {2, 4, 8, 16, 32}},
                          {"KWI", {1}},
                          {"VWM", {1, 2, 4, 8}},
                          {"VWN", {1, 2, 4, 8}},
                          {"STRM", {0}},
                          {"STRN", {0}},
                          {"SA", {0}},
                          {"SB", {0}},
                          {"KREG", {1, 2, 4, 8, 16}}};
  return gemmk == 0 ? k0 : k1;
}

const Grid& direct_grid() {
  static const Grid g = {{"WGD", {8, 16, 32, 64}},   {"MDIMCD", {8, 16, 32}}, {"NDIMCD", {8, 16, 32}},
                         {"MDIMAD", {8, 16, 32}},    {"NDIMBD", {8, 16, 32}}, {"KWID", {2, 8, 16}},
                         {"VWMD", {1, 2, 4, 8}},     {"VWND", {1, 2, 4, 8}},  {"PADA", {0, 1}},
                         {"PADB", {0, 1}}};
  return g;
}

// Sets tried first, in this order, after CLBlast's own and the active one: the search rarely
// gets more than a handful of candidates (each one is a build of CLBlast's GEMM program, 15-40 s
// on PoCL), so these span what matters most on a CPU: the work per work-item (MWG/MDIMC x
// NWG/NDIMC), vector widths, K-blocking, local memory (slow on PoCL) and the 2-D register kernel.
ClblastParameters xgemm_set(size_t mwg, size_t nwg, size_t kwg, size_t mdimc, size_t ndimc, size_t vwm,
                            size_t vwn, size_t sa_sb = 0, size_t gemmk = 0, size_t kreg = 1) {
  return {{"GEMMK", gemmk}, {"MWG", mwg},     {"NWG", nwg},     {"KWG", kwg},
          {"MDIMC", mdimc}, {"NDIMC", ndimc}, {"MDIMA", mdimc}, {"NDIMB", ndimc},
          {"KWI", gemmk == 0 ? 2u : 1u},      {"VWM", vwm},     {"VWN", vwn},
          {"STRM", 0},      {"STRN", 0},      {"SA", sa_sb},    {"SB", sa_sb},
          {"KREG", kreg}};
}

ClblastParameters direct_set(size_t wgd, size_t mdimcd, size_t ndimcd, size_t kwid, size_t vwmd, size_t vwnd) {
  return {{"WGD", wgd},       {"MDIMCD", mdimcd}, {"NDIMCD", ndimcd}, {"MDIMAD", mdimcd},
          {"NDIMBD", ndimcd}, {"KWID", kwid},     {"VWMD", vwmd},     {"VWND", vwnd},
          {"PADA", 1},        {"PADB", 1}};
}

const std::vector<ClblastParameters>& first_sets(const std::string& kernel) {
  static const std::vector<ClblastParameters> xgemm = {
      xgemm_set(128, 64, 32, 16, 8, 8, 4),       xgemm_set(64, 64, 32, 8, 8, 8, 8),
      xgemm_set(128, 128, 16, 16, 16, 8, 8),     xgemm_set(64, 128, 32, 16, 8, 4, 8),
      xgemm_set(64, 64, 1, 8, 8, 4, 4, 0, 1, 4), xgemm_set(32, 32, 16, 8, 8, 4, 4),
      xgemm_set(64, 64, 32, 16, 8, 4, 4, 1)};
  static const std::vector<ClblastParameters> direct = {
      direct_set(64, 8, 8, 2, 8, 8), direct_set(16, 8, 8, 2, 2, 2), direct_set(32, 16, 8, 8, 2, 4)};
  return kernel == "Xgemm" ? xgemm : direct;
}

template <class T>
const T& pick(const std::vector<T>& v, std::mt19937_64& rng) {
  return v[std::uniform_int_distribution<size_t>(0, v.size() - 1)(rng)];
}

}  // namespace

// Uniform over the grid, rejected until the constraints hold.
ClblastParameters sample_clblast_parameters(const std::string& kernel, const DeviceInfo& device,
                                            uint64_t seed, const ClblastParameters* around) {
  require(kernel == "Xgemm" || kernel == "XgemmDirect",
          "tune-gemm: no parameter grid for kernel '" + kernel + "'");
  std::mt19937_64 rng(seed);
  for (int attempt = 0; attempt < 100000; ++attempt) {
    const Grid& grid = kernel == "Xgemm"
                           ? xgemm_grid(around != nullptr ? around->at("GEMMK") : pick<size_t>({0, 1}, rng))
                           : direct_grid();
    ClblastParameters p;
    if (around == nullptr) {
      for (const auto& [name, values] : grid) p[name] = pick(values, rng);
    } else {
      p = *around;
      const int changes = std::uniform_int_distribution<int>(1, 2)(rng);
      for (int c = 0; c < changes; ++c) {
        auto it = std::next(grid.begin(), std::uniform_int_distribution<size_t>(0, grid.size() - 1)(rng));
        p[it->first] = pick(it->second, rng);
      }
      if (p == *around) continue;
    }
    if (clblast_constraint_violation(kernel, p, device).empty()) return p;
  }
  fail(Status::internal, "tune-gemm: no valid " + kernel + " parameter set found in its grid");
}

namespace {

struct Operands {
  Tensor a, b, c;
};

double flops(const TuneShape& s) { return 2.0 * s.m * s.n * s.k; }

GemmShape gemm_shape(const TuneShape& s) { return dense_gemm(s.trans_a, s.trans_b, s.m, s.n, s.k); }

// Seconds of one GEMM at `s`: the fastest of two runs, or of up to five when they are short
// (the fastest is the one least disturbed by other work on the machine).
double time_gemm(Context& ctx, const Operands& ops, const TuneShape& s) {
  using clock = std::chrono::steady_clock;
  double best = std::numeric_limits<double>::infinity(), total = 0;
  for (int run = 0; run < 5 && (run < 2 || total < 1.0); ++run) {
    const auto t0 = clock::now();
    gemm_on(GemmBackend::clblast, ctx, gemm_shape(s), 1.0f, ops.a, ops.b, 0.0f, ops.c);
    ctx.finish();
    const double seconds = std::chrono::duration<double>(clock::now() - t0).count();
    best = std::min(best, seconds);
    total += seconds;
  }
  ctx.take_timings();  // a profiling context would keep every event otherwise
  return best;
}

struct Trial {
  ClblastParameters params;
  std::vector<double> seconds;  // per shape; empty when CLBlast refused the set
  double score = std::numeric_limits<double>::infinity();  // sum of log seconds per flop
};

class Tuner {
 public:
  Tuner(Context& ctx, const TuneGemmOptions& o, std::ostream* log)
      : ctx_(ctx), log_(log), rng_(o.seed), start_(std::chrono::steady_clock::now()) {
    size_t a = 1, b = 1, c = 1;
    for (const TuneShape& s : o.shapes) {
      require(s.m > 0 && s.n > 0 && s.k > 0, "tune-gemm: shape " + tune_shape_name(s) + " has a zero dimension");
      a = std::max(a, s.m * s.k);
      b = std::max(b, s.k * s.n);
      c = std::max(c, s.m * s.n);
    }
    auto make = [&](size_t n, const char* name) {
      Tensor t = make_tensor(ctx, {static_cast<int64_t>(n)}, name);
      fill(ctx, t, 0.01f);  // values do not change the speed; finite ones avoid slow paths
      return t;
    };
    ops_ = {make(a, "A"), make(b, "B"), make(c, "C")};
  }

  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

  // Overrides `kernel` with `params` and times the shapes; a shape more than twice as slow as the
  // best so far ends the trial early (its score stays infinite).
  Trial run(const std::string& kernel, const ClblastParameters& params,
            const std::vector<TuneShape>& shapes, const Trial* best) {
    Trial t{params, {}, std::numeric_limits<double>::infinity()};
    ++tried_;
    try {
      apply_clblast_tuning(ctx_, ClblastTuning{ctx_.info().name, ctx_.info().driver_version, {{kernel, params}}},
                           "tune-gemm");
      // The first GEMM after an override builds CLBlast's GEMM program (every kernel of it).
      time_gemm(ctx_, ops_, TuneShape{1, 1, 1, shapes[0].trans_a, shapes[0].trans_b});
      double score = 0;
      for (size_t i = 0; i < shapes.size(); ++i) {
        const double s = time_gemm(ctx_, ops_, shapes[i]);
        t.seconds.push_back(s);
        score += std::log(s / flops(shapes[i]));
        if (best != nullptr && !best->seconds.empty() && s > 2 * best->seconds[i]) {
          score = std::numeric_limits<double>::infinity();
          break;
        }
      }
      t.score = score;
    } catch (const Error& e) {
      ++skipped_;
      t.seconds.clear();
      note(kernel + " {" + describe(params) + "} skipped: " + e.what());
      return t;
    }
    std::string line = kernel + " {" + describe(params) + "}:";
    for (size_t i = 0; i < t.seconds.size(); ++i)
      line += " " + tune_shape_name(shapes[i]) + " " + gflops_text(shapes[i], t.seconds[i]);
    if (std::isinf(t.score)) line += " (stopped: over twice the best time)";
    note(line);
    return t;
  }

  // Searches `kernel` from `baseline` (already timed) until `deadline` (seconds since the start):
  // the `starts` in order, then random sets and neighbours of the best.
  Trial search(const std::string& kernel, const Trial& baseline, const std::vector<ClblastParameters>& starts,
               const std::vector<TuneShape>& shapes, double deadline) {
    Trial best = baseline;
    std::set<ClblastParameters> seen = {baseline.params};
    auto consider = [&](const ClblastParameters& p) {
      if (!seen.insert(p).second) return;
      Trial t = run(kernel, p, shapes, &best);
      if (t.score < best.score) best = t;
    };
    // The first start (the active set) is timed whatever the budget, so a rerun never loses it.
    for (size_t i = 0; i < starts.size() && (i == 0 || elapsed() < deadline); ++i) consider(starts[i]);
    while (elapsed() < deadline) {
      // Two neighbours of the best for every fresh random set: local refinement with escapes.
      const bool fresh = best.seconds.empty() || std::uniform_int_distribution<int>(0, 2)(rng_) == 0;
      consider(sample_clblast_parameters(kernel, ctx_.info(), rng_(), fresh ? nullptr : &best.params));
    }
    return best;
  }

  void note(const std::string& line) {
    if (log_ == nullptr) return;
    char stamp[32];
    std::snprintf(stamp, sizeof stamp, "[%6.1f s] ", elapsed());
    *log_ << stamp << line << std::endl;
  }

  static std::string gflops_text(const TuneShape& s, double seconds) {
    char text[32];
    std::snprintf(text, sizeof text, "%.1f GFLOP/s", flops(s) / seconds * 1e-9);
    return text;
  }

  int tried() const { return tried_; }
  int skipped() const { return skipped_; }

 private:
  Context& ctx_;
  std::ostream* log_;
  std::mt19937_64 rng_;
  std::chrono::steady_clock::time_point start_;
  Operands ops_;
  int tried_ = 0, skipped_ = 0;
};

}  // namespace

std::string clblast_status_name(int status) {
  for (const StatusName& s : kStatusNames)
    if (static_cast<int>(s.code) == status) return std::string(s.name) + " (" + std::to_string(status) + ")";
  return "CLBlast status " + std::to_string(status);
}

const std::vector<std::string>& clblast_gemm_kernels() {
  static const std::vector<std::string> kernels = {"Xgemm", "XgemmDirect", "GemmRoutine", "Copy",
                                                   "Pad",   "Transpose",   "Padtranspose"};
  return kernels;
}

ClblastParameters current_clblast_parameters(const Context& ctx, const std::string& kernel) {
  std::unordered_map<std::string, size_t> values;
  const auto status =
      clblast::RetrieveParameters(ctx.device()(), kernel, clblast::Precision::kSingle, values);
  if (status != clblast::StatusCode::kSuccess)
    fail_status(status, "clblast::RetrieveParameters", "kernel " + kernel + " on " + ctx.info().name);
  return ClblastParameters(values.begin(), values.end());
}

std::string clblast_constraint_violation(const std::string& kernel, const ClblastParameters& p,
                                         const DeviceInfo& device) {
  for (const auto& [name, value] : p) {
    if (kSwitches.count(name) != 0 ? value > 1 : value == 0)
      return name + "=" + std::to_string(value) + (kSwitches.count(name) != 0 ? " is not 0 or 1" : " must be at least 1");
  }
  auto has = [&](std::initializer_list<const char*> names) {
    return std::all_of(names.begin(), names.end(), [&](const char* n) { return p.count(n) != 0; });
  };
  if (kernel == "Xgemm" && has({"GEMMK", "MWG", "NWG", "KWG", "MDIMC", "NDIMC", "MDIMA", "NDIMB",
                                "KWI", "VWM", "VWN", "SA", "SB", "KREG"})) {
    std::string why = check_rules(p, {{"KWG", "KWI", nullptr, nullptr},
                                      {"MWG", "MDIMC", "VWM", nullptr},
                                      {"NWG", "NDIMC", "VWN", nullptr},
                                      {"MWG", "MDIMA", "VWM", nullptr},
                                      {"NWG", "NDIMB", "VWN", nullptr}});
    if (why.empty())
      why = p.at("GEMMK") == 0 ? check_rules(p, {{"KWG", "MDIMC", "NDIMC", "MDIMA"},
                                                 {"KWG", "MDIMC", "NDIMC", "NDIMB"}})
                               : check_rules(p, {{"KREG", "VWN", nullptr, nullptr}});
    if (why.empty())
      why = check_device_limits(p.at("MDIMC") * p.at("NDIMC"),
                                4 * p.at("KWG") * (p.at("SA") * p.at("MWG") + p.at("SB") * p.at("NWG")),
                                device);
    return why;
  }
  if (kernel == "XgemmDirect" && has({"WGD", "MDIMCD", "NDIMCD", "MDIMAD", "NDIMBD", "KWID",
                                      "VWMD", "VWND", "PADA", "PADB"})) {
    std::string why = check_rules(p, {{"WGD", "KWID", nullptr, nullptr},
                                      {"WGD", "MDIMCD", "VWMD", nullptr},
                                      {"WGD", "NDIMCD", "VWND", nullptr},
                                      {"WGD", "MDIMAD", "VWMD", nullptr},
                                      {"WGD", "NDIMBD", "VWND", nullptr},
                                      {"WGD", "MDIMCD", "NDIMCD", "MDIMAD"},
                                      {"WGD", "MDIMCD", "NDIMCD", "NDIMBD"}});
    if (why.empty()) {
      const size_t wgd = p.at("WGD");
      why = check_device_limits(p.at("MDIMCD") * p.at("NDIMCD"),
                                4 * wgd * (2 * wgd + p.at("PADA") + p.at("PADB")), device);
    }
    return why;
  }
  // m * n * k is compared with its cube in 64 bits.
  if (kernel == "GemmRoutine" && p.count("XGEMM_MIN_INDIRECT_SIZE") != 0 &&
      p.at("XGEMM_MIN_INDIRECT_SIZE") > (size_t{1} << 21))
    return "XGEMM_MIN_INDIRECT_SIZE=" + std::to_string(p.at("XGEMM_MIN_INDIRECT_SIZE")) +
           " is over 2^21";
  return "";
}

void apply_clblast_tuning(const Context& ctx, const ClblastTuning& tuning, const std::string& source) {
  const auto& known = clblast_gemm_kernels();
  // Everything is checked before the first override, so a bad entry changes nothing.
  for (const auto& [kernel, params] : tuning.kernels) {
    const std::string where = "CLBlast tuning from " + source + ", kernel '" + kernel + "'";
    require(std::find(known.begin(), known.end(), kernel) != known.end(),
            where + ": not one of the GEMM's kernels (" + join_names(known) + ")");
    std::vector<std::string> missing, unknown;
    const ClblastParameters expected = current_clblast_parameters(ctx, kernel);
    for (const auto& e : expected)
      if (params.count(e.first) == 0) missing.push_back(e.first);
    for (const auto& e : params)
      if (expected.count(e.first) == 0) unknown.push_back(e.first);
    require(missing.empty(), where + ": missing parameter(s) " + join_names(missing) +
                                 " (CLBlast needs a complete set: kMissingOverrideParameter)");
    require(unknown.empty(), where + ": unknown parameter(s) " + join_names(unknown));
    const std::string why = clblast_constraint_violation(kernel, params, ctx.info());
    require(why.empty(), where + ": invalid parameter set: " + why);
  }
  for (const auto& [kernel, params] : tuning.kernels) {
    const std::unordered_map<std::string, size_t> values(params.begin(), params.end());
    const auto status =
        clblast::OverrideParameters(ctx.device()(), kernel, clblast::Precision::kSingle, values);
    if (status != clblast::StatusCode::kSuccess)
      fail_status(status, "clblast::OverrideParameters",
                  "CLBlast tuning from " + source + ", kernel '" + kernel + "' {" + describe(params) + "}");
  }
}

void ensure_clblast_tuning(Context& ctx) {
  std::lock_guard<std::mutex> lock(state_mutex());
  ensure_locked(ctx);
}

ClblastTuning clblast_database_tuning(Context& ctx) {
  std::lock_guard<std::mutex> lock(state_mutex());
  ensure_locked(ctx);
  return device_state(ctx).database;
}

const std::vector<ClblastTuning>& shipped_clblast_tunings() { return kShipped; }

const ClblastTuning* find_clblast_tuning(const std::vector<ClblastTuning>& entries, const Context& ctx) {
  for (const ClblastTuning& t : entries)
    if (t.device == ctx.info().name && t.driver == ctx.info().driver_version) return &t;
  return nullptr;
}

std::optional<ChosenClblastTuning> choose_clblast_tuning(const Context& ctx, const std::string& file) {
  if (!file.empty()) {
    const auto entries = read_clblast_tuning_file(file);
    if (const ClblastTuning* t = find_clblast_tuning(entries, ctx))
      return ChosenClblastTuning{*t, "'" + file + "'"};
  }
  if (const ClblastTuning* t = find_clblast_tuning(shipped_clblast_tunings(), ctx))
    return ChosenClblastTuning{*t, "the shipped CLBlast tuning table"};
  return std::nullopt;
}

TuneShape parse_tune_shape(const std::string& text) {
  TuneShape s;
  unsigned long long m = 0, n = 0, k = 0;
  char ta = 'N', tb = 'T', end = 0;
  const int got = std::sscanf(text.c_str(), "%llux%llux%llu:%c%c%c", &m, &n, &k, &ta, &tb, &end);
  auto trans = [](char c) { return c == 'T' || c == 't'; };
  auto valid = [](char c) { return std::string("NnTt").find(c) != std::string::npos; };
  require((got == 3 || got == 5) && m > 0 && n > 0 && k > 0 && valid(ta) && valid(tb) &&
              (got == 3 || text.find(':') + 3 == text.size()),
          "tune-gemm: shape '" + text + "' is not MxNxK or MxNxK:TT (T/N for op(A), op(B))");
  s.m = m;
  s.n = n;
  s.k = k;
  s.trans_a = trans(ta) ? Trans::yes : Trans::no;
  s.trans_b = trans(tb) ? Trans::yes : Trans::no;
  return s;
}

std::string tune_shape_name(const TuneShape& s) {
  return std::to_string(s.m) + "x" + std::to_string(s.n) + "x" + std::to_string(s.k) + ":" +
         (s.trans_a == Trans::yes ? "T" : "N") + (s.trans_b == Trans::yes ? "T" : "N");
}

TuneGemmReport tune_gemm(Context& ctx, const TuneGemmOptions& options, std::ostream* log) {
  require(!options.shapes.empty(), "tune-gemm: no shapes to time");
  require(options.budget_s >= 0, "tune-gemm: the budget must not be negative");
  const ClblastTuning database = clblast_database_tuning(ctx);
  ClblastTuning active{ctx.info().name, ctx.info().driver_version, {}};
  for (const std::string& kernel : clblast_gemm_kernels())
    active.kernels[kernel] = current_clblast_parameters(ctx, kernel);

  // Which kernel serves a shape (CLBlast's rule: direct below XGEMM_MIN_INDIRECT_SIZE^3).
  const size_t threshold = active.kernels.at("GemmRoutine").at("XGEMM_MIN_INDIRECT_SIZE");
  auto is_direct = [&](const TuneShape& s) {
    return static_cast<double>(s.m) * s.n * s.k < std::pow(static_cast<double>(threshold), 3.0);
  };
  std::map<std::string, std::vector<TuneShape>> shapes_of;
  for (const TuneShape& s : options.shapes) shapes_of[is_direct(s) ? "XgemmDirect" : "Xgemm"].push_back(s);
  // Cheap shapes first: a slow candidate is stopped before it reaches the expensive ones.
  for (auto& entry : shapes_of)
    std::stable_sort(entry.second.begin(), entry.second.end(),
                     [](const TuneShape& a, const TuneShape& b) { return flops(a) < flops(b); });

  Tuner tuner(ctx, options, log);
  TuneGemmReport report;
  report.tuning = active;
  std::map<std::string, Trial> database_trials, best_trials;
  auto restore = [&] { apply_clblast_tuning(ctx, active, "the parameters active before tune-gemm"); };
  try {
    // Each kernel gets a share of the budget in proportion to its shapes.
    size_t done_shapes = 0;
    for (const std::string kernel : {"Xgemm", "XgemmDirect"}) {
      const auto& shapes = shapes_of[kernel];
      if (shapes.empty()) continue;
      done_shapes += shapes.size();
      const double deadline = options.budget_s * static_cast<double>(done_shapes) / options.shapes.size();
      database_trials[kernel] = tuner.run(kernel, database.kernels.at(kernel), shapes, nullptr);
      std::vector<ClblastParameters> starts = {active.kernels.at(kernel)};
      for (const auto& p : first_sets(kernel))
        if (clblast_constraint_violation(kernel, p, ctx.info()).empty()) starts.push_back(p);
      best_trials[kernel] = tuner.search(kernel, database_trials[kernel], starts, shapes, deadline);
      if (!best_trials[kernel].seconds.empty()) report.tuning.kernels[kernel] = best_trials[kernel].params;
      // Later phases run with the best set of this kernel in place.
      apply_clblast_tuning(ctx, ClblastTuning{active.device, active.driver, {{kernel, report.tuning.kernels.at(kernel)}}},
                           "tune-gemm");
    }
    for (const std::string kernel : {"Xgemm", "XgemmDirect"}) {
      const auto& shapes = shapes_of[kernel];
      const Trial& base = database_trials[kernel];
      const Trial& best = best_trials[kernel];
      for (size_t i = 0; i < shapes.size(); ++i) {
        TunedShapeTiming timing{shapes[i], kernel == std::string("XgemmDirect"), 0, 0};
        if (i < base.seconds.size()) timing.database_gflops = flops(shapes[i]) / base.seconds[i] * 1e-9;
        if (i < best.seconds.size()) timing.tuned_gflops = flops(shapes[i]) / best.seconds[i] * 1e-9;
        report.shapes.push_back(timing);
      }
    }
  } catch (...) {
    restore();
    throw;
  }
  restore();
  report.tried = tuner.tried();
  report.skipped = tuner.skipped();
  report.seconds = tuner.elapsed();
  return report;
}

void write_clblast_tuning_file(const std::string& path, const TuneGemmReport& report) {
  json doc = json{{"format", kClblastTuningFormat}, {"version", kClblastTuningVersion}, {"entries", json::array()}};
  if (std::ifstream(path).good()) doc = parse_clblast_tuning_document(io::read_file(path), path);  // keep the other devices' entries
  json& entries = doc["entries"];
  json entry = entry_json(report.tuning);
  json measured = json::array();
  for (const TunedShapeTiming& t : report.shapes)
    measured.push_back({{"shape", tune_shape_name(t.shape)},
                        {"kernel", t.direct ? "XgemmDirect" : "Xgemm"},
                        {"database_gflops", t.database_gflops},
                        {"tuned_gflops", t.tuned_gflops}});
  entry["measurements"] = measured;
  auto same = [&](const json& e) {
    return e.value("device", "") == report.tuning.device && e.value("driver", "") == report.tuning.driver;
  };
  entries.erase(std::remove_if(entries.begin(), entries.end(), same), entries.end());
  entries.push_back(entry);
  io::write_file_atomic(path, doc.dump(2) + "\n");
}

}  // namespace coamd
