// CLBlast tuning: the shipped table is complete and valid for this CLBlast, GEMMs under it match
// the double reference, bad tuning files and parameter sets are clear errors, and the tuner
// returns a valid set. CLBlast builds its GEMM program once per parameter set (15-25 s on a cold
// PoCL cache), so only two tests run GEMMs, on two sets.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <set>

#include <nlohmann/json.hpp>

#include "blas/clblast_tuning.h"
#include "blas/gemm.h"
#include "op_test.h"

namespace coamd::test {
namespace {

// Float accumulation over K <= 600 against a double reference (the bound of tests/ops/test_gemm).
constexpr double kBound = 1e-11;

std::string temp_path(const std::string& name) {
  return std::string(COAMD_BINARY_DIR) + "/test_clblast_tuning_" + name;
}

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = temp_path(name);
  std::ofstream(path) << text;
  return path;
}

// A tuning file with one entry for the test device holding `kernels` (JSON).
std::string tuning_file(const std::string& name, const std::string& kernels) {
  const std::string entry = "{\"device\": " + nlohmann::json(ctx().info().name).dump() +
                            ", \"driver\": " + nlohmann::json(ctx().info().driver_version).dump() +
                            ", \"kernels\": " + kernels + "}";
  return write_temp(name, "{\"format\": \"coamd-clblast-tuning\", \"version\": 1, \"entries\": [" +
                              entry + "]}");
}

// Runs `call`, expecting coamd::Error with `status` whose message contains every one of `parts`.
template <class F>
void expect_error(F call, Status status, const std::vector<std::string>& parts) {
  try {
    call();
    ADD_FAILURE() << "expected an error containing '" << parts.front() << "'";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), status) << e.what();
    for (const std::string& part : parts)
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << "'" << part << "' not in: " << e.what();
  }
}

TEST(ClblastTuning, ShippedTableIsCompleteAndValidForThisClblast) {
  ASSERT_FALSE(shipped_clblast_tunings().empty());
  for (const ClblastTuning& t : shipped_clblast_tunings()) {
    SCOPED_TRACE(t.device + " / " + t.driver);
    EXPECT_TRUE(t.kernels.count("Xgemm") != 0);
    for (const auto& [kernel, params] : t.kernels) {
      std::set<std::string> want, got;
      for (const auto& p : current_clblast_parameters(ctx(), kernel)) want.insert(p.first);
      for (const auto& p : params) got.insert(p.first);
      EXPECT_EQ(got, want) << kernel;
      EXPECT_EQ(clblast_constraint_violation(kernel, params, ctx().info()), "") << kernel;
    }
  }
}

// The shipped Xgemm and XgemmDirect sets (applied whatever the test device is) through
// COAMD_GEMM=clblast: sizes straddle the tiles, both transposes, strided operands; the small
// cases run on XgemmDirect, the larger ones on Xgemm (XGEMM_MIN_INDIRECT_SIZE is lowered for
// that: the shipped threshold sends every size here to XgemmDirect).
TEST(ClblastTuning, ShippedParametersGiveCorrectGemms) {
  ensure_clblast_tuning(ctx());  // so the lazy first-GEMM hook cannot replace the sets below
  ClblastTuning shipped = shipped_clblast_tunings().front();
  ASSERT_EQ(setenv("COAMD_GEMM", "clblast", 1), 0);
  struct Case {
    int m, n, k;
    Trans ta, tb;
    int pad;
  };
  const Case cases[] = {{1, 1, 1, Trans::no, Trans::no, 0},     {15, 17, 63, Trans::no, Trans::yes, 3},
                        {16, 65, 64, Trans::yes, Trans::no, 0}, {65, 63, 17, Trans::yes, Trans::yes, 1},
                        {49, 129, 600, Trans::no, Trans::yes, 0}, {129, 127, 257, Trans::yes, Trans::no, 2}};
  // One threshold (one build of CLBlast's program) that splits the cases between the kernels.
  const size_t threshold = 64;
  shipped.kernels["GemmRoutine"] = {{"XGEMM_MIN_INDIRECT_SIZE", threshold}};
  apply_clblast_tuning(ctx(), shipped, "the test");
  for (const auto& [kernel, params] : shipped.kernels)
    EXPECT_EQ(current_clblast_parameters(ctx(), kernel), params) << kernel;
  int direct = 0;
  for (const Case& c : cases) {
    const uint64_t seed = fresh_seed();
    const bool is_direct = int64_t{c.m} * c.n * c.k < int64_t{threshold} * threshold * threshold;
    direct += is_direct;
    SCOPED_TRACE("m=" + std::to_string(c.m) + " n=" + std::to_string(c.n) + " k=" + std::to_string(c.k) +
                 " ta=" + std::to_string(c.ta == Trans::yes) + " tb=" + std::to_string(c.tb == Trans::yes) +
                 " pad=" + std::to_string(c.pad) + (is_direct ? " XgemmDirect" : " Xgemm") +
                 " seed=" + std::to_string(seed));
    const int a_rows = c.ta == Trans::no ? c.m : c.k, a_cols = c.ta == Trans::no ? c.k : c.m;
    const int b_rows = c.tb == Trans::no ? c.k : c.n, b_cols = c.tb == Trans::no ? c.n : c.k;
    GemmShape s = dense_gemm(c.ta, c.tb, c.m, c.n, c.k);
    s.lda = a_cols + c.pad;
    s.ldb = b_cols + c.pad;
    s.ldc = c.n + c.pad;
    // Stored operands are dense values plus padding columns that a correct GEMM never reads
    // (A, B) or never writes (C: the reference keeps them).
    auto stored = [&](const ref::Mat& values, int ld, uint64_t pad_seed) {
      ref::Mat full = random_mat(values.rows(), ld, pad_seed);
      full.leftCols(values.cols()) = values;
      return full;
    };
    const ref::Mat av = random_mat(a_rows, a_cols, seed), bv = random_mat(b_rows, b_cols, seed + 1);
    const ref::Mat c0 = random_mat(c.m, c.n, seed + 2);
    const ref::Mat cs = stored(c0, s.ldc, seed + 5);
    Guarded ga({a_rows, static_cast<int>(s.lda)}, "A"), gb({b_rows, static_cast<int>(s.ldb)}, "B");
    Guarded gc({c.m, static_cast<int>(s.ldc)}, "C");
    ga.set(flat(stored(av, s.lda, seed + 3)));
    gb.set(flat(stored(bv, s.ldb, seed + 4)));
    gc.set(flat(cs));
    gemm(ctx(), s, 0.75f, ga.tensor(), gb.tensor(), 0.5f, gc.tensor());
    ref::Mat want = cs;
    want.leftCols(c.n) = 0.75 * (c.ta == Trans::yes ? ref::Mat(av.transpose()) : av) *
                             (c.tb == Trans::yes ? ref::Mat(bv.transpose()) : bv) +
                         0.5 * c0;
    expect_nmse(gc.get(), flat(want), kBound, "gemm with the shipped CLBlast parameters");
  }
  EXPECT_EQ(direct, 4) << "both kernels are covered";
  unsetenv("COAMD_GEMM");
}

TEST(ClblastTuning, BadTuningFilesAreClearErrors) {
  const std::string missing = temp_path("does_not_exist.json");
  std::remove(missing.c_str());
  expect_error([&] { choose_clblast_tuning(ctx(), missing); }, Status::io_error, {missing});
  const std::string garbage = write_temp("garbage.json", "{\"format\": \"coamd-clblast-tuning\", ");
  expect_error([&] { choose_clblast_tuning(ctx(), garbage); }, Status::format_error, {garbage});
  const std::string other = write_temp("other.json", "{\"format\": \"safetensors\", \"version\": 1}");
  expect_error([&] { choose_clblast_tuning(ctx(), other); }, Status::format_error,
               {other, "not a CLBlast tuning file"});
  const std::string no_kernels = write_temp(
      "no_kernels.json", "{\"format\": \"coamd-clblast-tuning\", \"version\": 1, \"entries\": [{\"device\": \"x\"}]}");
  expect_error([&] { choose_clblast_tuning(ctx(), no_kernels); }, Status::format_error, {no_kernels});

  // Well-formed files whose parameter sets CLBlast would refuse: nothing is overridden.
  const ClblastParameters before = current_clblast_parameters(ctx(), "Xgemm");
  auto expect_refused = [&](const std::string& name, const std::string& kernels,
                            const std::vector<std::string>& parts) {
    const std::string path = tuning_file(name, kernels);
    const auto chosen = choose_clblast_tuning(ctx(), path);
    ASSERT_TRUE(chosen.has_value());
    std::vector<std::string> all = parts;
    all.push_back(path);
    expect_error([&] { apply_clblast_tuning(ctx(), chosen->tuning, chosen->source); },
                 Status::invalid_argument, all);
    EXPECT_EQ(current_clblast_parameters(ctx(), "Xgemm"), before);
  };
  nlohmann::json xgemm = before;
  nlohmann::json partial = xgemm;
  partial.erase("KWI");
  expect_refused("partial.json", "{\"Xgemm\": " + partial.dump() + "}", {"KWI", "kMissingOverrideParameter"});
  nlohmann::json extra = xgemm;
  extra["FOO"] = 1;
  expect_refused("extra.json", "{\"Xgemm\": " + extra.dump() + "}", {"unknown parameter", "FOO"});
  nlohmann::json bad_tile = xgemm;
  bad_tile["MWG"] = 48;
  bad_tile["MDIMC"] = 16;
  bad_tile["VWM"] = 2;
  expect_refused("bad_tile.json", "{\"Xgemm\": " + bad_tile.dump() + "}", {"MWG=48", "MDIMC*VWM=32"});
  // Valid tiles whose work-group (MDIMC x 8) is larger than the device allows.
  size_t wide = 1;
  while (wide <= ctx().info().max_work_group_size) wide *= 2;
  nlohmann::json too_big = xgemm;
  for (const char* name : {"MDIMC", "MDIMA", "MWG", "KWG"}) too_big[name] = wide;
  for (const char* name : {"NDIMC", "NDIMB"}) too_big[name] = 8;
  too_big.update({{"GEMMK", 0}, {"NWG", 64}, {"KWI", 2}, {"VWM", 1}, {"VWN", 1}, {"SA", 0}, {"SB", 0}});
  expect_refused("too_big.json", "{\"Xgemm\": " + too_big.dump() + "}", {"work-group"});
  // A good Xgemm beside an unknown kernel: the good one is not applied either.
  nlohmann::json changed = xgemm;
  changed["KWI"] = xgemm["KWI"].get<size_t>() == 1 ? 2 : 1;
  expect_refused("unknown_kernel.json", "{\"Xgemm\": " + changed.dump() + ", \"Xfoo\": {}}", {"Xfoo"});
}

TEST(ClblastTuning, SampledCandidatesAreValidAndVaried) {
  for (const std::string kernel : {"Xgemm", "XgemmDirect"}) {
    std::set<ClblastParameters> distinct;
    const ClblastParameters names = current_clblast_parameters(ctx(), kernel);
    for (uint64_t seed = 1; seed <= 200; ++seed) {
      const ClblastParameters p = sample_clblast_parameters(kernel, ctx().info(), seed);
      EXPECT_EQ(clblast_constraint_violation(kernel, p, ctx().info()), "") << kernel;
      ASSERT_EQ(p.size(), names.size()) << kernel;
      for (const auto& [name, value] : names) EXPECT_EQ(p.count(name), 1u) << kernel << " " << name;
      distinct.insert(p);
      // A neighbour differs in one or two parameters.
      const ClblastParameters q = sample_clblast_parameters(kernel, ctx().info(), seed + 1000, &p);
      int differ = 0;
      for (const auto& [name, value] : p) differ += q.at(name) != value;
      EXPECT_TRUE(differ == 1 || differ == 2) << kernel << " " << differ;
      EXPECT_EQ(clblast_constraint_violation(kernel, q, ctx().info()), "") << kernel;
    }
    EXPECT_GT(distinct.size(), 150u) << kernel;
  }
  expect_error([&] { sample_clblast_parameters("Copy", ctx().info(), 1); }, Status::invalid_argument, {"Copy"});
}

// With no budget the tuner times CLBlast's own set and the active one and returns the faster:
// a complete valid set, written to a file that reads back and selects the same entry, and the
// active parameters are back in place afterwards.
TEST(ClblastTuning, TunerOnTinyBudgetReturnsAValidSetAndFile) {
  ensure_clblast_tuning(ctx());
  ClblastTuning before;
  for (const std::string& kernel : clblast_gemm_kernels())
    before.kernels[kernel] = current_clblast_parameters(ctx(), kernel);
  const double threshold = static_cast<double>(before.kernels.at("GemmRoutine").at("XGEMM_MIN_INDIRECT_SIZE"));
  TuneGemmOptions options;
  options.shapes = {parse_tune_shape("49x64x40:NT"), parse_tune_shape("33x17x65:TN")};
  options.budget_s = 0;
  const TuneGemmReport report = tune_gemm(ctx(), options, nullptr);
  EXPECT_GE(report.tried, 1);
  EXPECT_EQ(report.tuning.device, ctx().info().name);
  ASSERT_EQ(report.shapes.size(), 2u);
  double gain = 1;  // the tuner ranks sets by the geometric mean over the shapes
  for (const TunedShapeTiming& t : report.shapes) {
    EXPECT_EQ(t.direct, static_cast<double>(t.shape.m) * t.shape.n * t.shape.k < std::pow(threshold, 3.0))
        << tune_shape_name(t.shape);
    EXPECT_GT(t.tuned_gflops, 0) << tune_shape_name(t.shape);
    EXPECT_GT(t.database_gflops, 0) << tune_shape_name(t.shape);
    gain *= t.tuned_gflops / t.database_gflops;
  }
  EXPECT_GE(gain, 0.999) << "CLBlast's own set is one of the candidates";
  for (const std::string& kernel : clblast_gemm_kernels()) {
    ASSERT_EQ(report.tuning.kernels.count(kernel), 1u) << kernel;
    EXPECT_EQ(clblast_constraint_violation(kernel, report.tuning.kernels.at(kernel), ctx().info()), "");
    EXPECT_EQ(current_clblast_parameters(ctx(), kernel), before.kernels.at(kernel)) << "restored " << kernel;
  }
  const std::string path = temp_path("written.json");
  std::remove(path.c_str());
  write_clblast_tuning_file(path, report);
  write_clblast_tuning_file(path, report);  // replaces this device's entry instead of adding one
  const auto entries = read_clblast_tuning_file(path);
  ASSERT_EQ(entries.size(), 1u);
  EXPECT_EQ(entries[0].kernels, report.tuning.kernels);
  const auto chosen = choose_clblast_tuning(ctx(), path);
  ASSERT_TRUE(chosen.has_value());
  EXPECT_EQ(chosen->tuning.kernels, report.tuning.kernels);
  EXPECT_NE(chosen->source.find(path), std::string::npos);
}

TEST(ClblastTuning, ShapeParsing) {
  const TuneShape s = parse_tune_shape("6272x1024x512:TN");
  EXPECT_EQ(s.m, 6272u);
  EXPECT_EQ(s.n, 1024u);
  EXPECT_EQ(s.k, 512u);
  EXPECT_EQ(s.trans_a, Trans::yes);
  EXPECT_EQ(s.trans_b, Trans::no);
  EXPECT_EQ(tune_shape_name(parse_tune_shape("4x5x6")), "4x5x6:NT");
  for (const char* bad : {"4x5", "0x5x6", "4x5x6:NX", "4x5x6:NTT", "axbxc"})
    expect_error([&] { parse_tune_shape(bad); }, Status::invalid_argument, {bad});
}

}  // namespace
}  // namespace coamd::test
