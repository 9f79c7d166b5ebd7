// coamd synth-report on constructed datasets: the per-action pooling, the label mapping and the
// table, procedural beside a Bandai-2 layout directory.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "../data/data_test.h"
#include "constructed_clips.h"
#include "data/humanml3d.h"
#include "data/npy.h"
#include "eval/synth_report.h"
#include "runtime/error.h"

namespace coamd::eval {
namespace {

using coamd::test::TempDir;

SynthReportOptions report_of(const std::string& data, const std::string& real) {
  SynthReportOptions o;
  o.data_dir = data;
  o.real_dir = real;
  return o;
}

// One table row's procedural and real cells ("" when the row is missing).
std::pair<std::string, std::string> cells(const std::string& table, const std::string& action, const std::string& stat) {
  const std::string key = "| " + action + " | " + stat + " | ";
  const size_t at = table.find(key);
  if (at == std::string::npos) return {};
  const size_t a = at + key.size(), b = table.find(" | ", a), c = table.find(" | ", b + 3);
  return {table.substr(a, b - a), table.substr(b + 3, c - b - 3)};
}

void write_synth_dir(const std::string& dir) {
  const data::Motion walk = test::two_feet();
  const std::vector<data::Caption> captions = {{"a person walks forward", {}}};
  data::write_humanml3d_clip(dir, "000000", walk, captions);
  data::write_humanml3d_clip(dir, "000001", walk, captions);
  data::write_humanml3d_clip(dir, "000002", test::standing(30), captions);
  for (const char* id : {"000000", "000001", "000002"}) data::add_to_split(dir, "all", id);
  // Only single-label clips count: 000001 also waves, and 000002 has no mapped label.
  std::ofstream(dir + "/labels.json") << R"({"000000": ["walk forward"], "000001": ["walk forward", "wave left hand"],
                                             "000002": ["squat"]})";
}

TEST(SynthReport, PoolsSingleLabelClipsBesideTheMappedRealContent) {
  TempDir synth, real;
  write_synth_dir(synth.path());
  // Bandai-2 layout: the same walk twice as content "walk", and a wave that the procedural set lacks.
  const data::Motion walk = test::two_feet(), wave = test::standing(25);
  std::vector<float> joints(walk.xyz);
  joints.insert(joints.end(), walk.xyz.begin(), walk.xyz.end());
  joints.insert(joints.end(), wave.xyz.begin(), wave.xyz.end());
  data::write_npy(real / "joints.npy", joints.data(), {105, 22, 3});
  std::ofstream(real / "index.tsv")
      << "clip_id\tstart_frame\tnum_frames\tcontent\tsource\tsrc_fps\tsrc_frames\tstyle\ttake\ttpose_dropped\n"
      << "w1\t0\t40\twalk\ts\t30\t60\tnormal\t001\t0\n"
      << "w2\t40\t40\twalk\ts\t30\t60\tactive\t001\t0\n"
      << "v1\t80\t25\twave-left-hand\ts\t30\t38\tnormal\t001\t0\n";
  const std::string table = synth_report(report_of(synth.path(), real.path()));
  EXPECT_EQ(cells(table, "walk forward", "clips"), std::make_pair(std::string("1.000"), std::string("2.000")));
  EXPECT_EQ(cells(table, "walk forward", "frames"), std::make_pair(std::string("40.0"), std::string("80.0")));
  // Hand-computed on the constructed walk (tests/eval/test_kinematics.cpp): steps of
  // hypot(0.2, 0.4) m, 120 steps/min, ankle peaks 0.20 / 0.25 / 0.30 m, no spikes.
  EXPECT_EQ(cells(table, "walk forward", "step length p50 (m)"), std::make_pair(std::string("0.447"), std::string("0.447")));
  EXPECT_EQ(cells(table, "walk forward", "cadence p50 (steps/min)"), std::make_pair(std::string("120"), std::string("120")));
  EXPECT_EQ(cells(table, "walk forward", "swing ankle peak p50 (m)"), std::make_pair(std::string("0.250"), std::string("0.250")));
  // p95 of {0.20, 0.25, 0.30} interpolates at 1.9 of 2; of the real set (each value twice) at 4.75 of 5.
  EXPECT_EQ(cells(table, "walk forward", "swing ankle peak p95 (m)"), std::make_pair(std::string("0.295"), std::string("0.300")));
  EXPECT_EQ(cells(table, "walk forward", "one-frame spike (share of frames)"), std::make_pair(std::string("0"), std::string("0")));
  EXPECT_NE(table.find("| walk forward | frames with a joint over real accel p99.9 (share) |"), std::string::npos);
  EXPECT_EQ(cells(table, "wave left hand", "clips").first, "") << "no procedural wave: no rows";
  EXPECT_EQ(cells(table, "squat", "clips").first, "") << "not a Bandai-2 action";
  // Procedural only: the real column is empty.
  const std::string alone = synth_report(report_of(synth.path(), ""));
  EXPECT_EQ(cells(alone, "walk forward", "cadence p50 (steps/min)"), std::make_pair(std::string("120"), std::string("-")));
}

TEST(SynthReport, MissingDirectoriesAreErrors) {
  TempDir empty;
  EXPECT_THROW(synth_report(report_of("", "")), Error);
  EXPECT_THROW(synth_report(report_of(empty / "nothing", "")), Error);
  TempDir synth;
  write_synth_dir(synth.path());
  EXPECT_THROW(synth_report(report_of(synth.path(), empty / "no-bandai")), Error);
}

}  // namespace
}  // namespace coamd::eval
