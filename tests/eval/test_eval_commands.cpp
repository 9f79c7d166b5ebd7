// The evaluation commands beyond table 1 on tiny random models (eval_fixture.h): the ablation rows
// and sweeps of `eval generation` (tables 7, 8), `eval edit` (table 6) with its seams, and the
// CLI of eval generation --rows, eval edit, eval recognition, eval retrieval and eval ae with their JSON.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "eval/edit_eval.h"
#include "eval/kinematics.h"
#include "eval_fixture.h"
#include "generate/edit.h"
#include "io/atomic_file.h"
#include "io/sha256.h"
#include "op_test.h"
#include "ops/philox.h"

namespace coamd::test {
namespace {

namespace fs = std::filesystem;

bool same_scores(const eval::GenerationScores& a, const eval::GenerationScores& b) {
  return a.matching.r_precision == b.matching.r_precision && a.matching.mm_dist == b.matching.mm_dist &&
         a.fid == b.fid && a.diversity == b.diversity && a.clip_score == b.clip_score;
}

TEST(EvalAblations, RowsByKeyAndSweeps) {
  const generate::GenerateOptions base;
  const auto rows = eval::generation_variants({"guided", "no-mar", "once", "mar-j", "mar-jb", "mar-jm", "mar-jbm"}, {}, {}, base);
  ASSERT_EQ(rows.size(), 7u);
  const char* names[] = {"CoAMD", "w/o MAR", "w/o autoregression", "w/ MAR(J)", "w/ MAR(J+B)", "w/ MAR(J+M)", "w/ MAR(J+B+M)"};
  for (size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i].name, names[i]);
    EXPECT_EQ(rows[i].generation.guidance, i != 1) << names[i];
    EXPECT_EQ(rows[i].generation.guidance_at_end, i == 2) << names[i];
    EXPECT_TRUE(std::isnan(rows[i].generation.flow.guidance_scale)) << names[i];  // the model's own
    EXPECT_EQ(rows[i].generation.gamma, base.gamma);
  }
  using W = std::array<float, models::kMarEmbeddings>;
  EXPECT_EQ(rows[0].generation.weights.w, (W{0.7f, 0.1f, 0.1f, 0.1f}));  // the paper's J+B+M
  EXPECT_EQ(rows[3].generation.weights.w, models::GuidanceWeights::joint_only().w);
  EXPECT_EQ(rows[4].generation.weights.w, (W{0.0f, 0.5f, 0.5f, 0.0f}));
  EXPECT_EQ(rows[5].generation.weights.w, (W{0.0f, 0.5f, 0.0f, 0.5f}));
  EXPECT_EQ(rows[6].generation.weights.w, rows[0].generation.weights.w);

  // Sweeps: every CFG scale, and every gamma of the guided rows only (gamma means nothing without).
  const auto sweep = eval::generation_variants({"no-mar", "guided"}, {1.0f, 2.0f}, {0.5f, 1.0f}, base);
  ASSERT_EQ(sweep.size(), 6u);
  EXPECT_EQ(sweep[0].name, "w/o MAR, cfg 1");
  EXPECT_EQ(sweep[1].name, "w/o MAR, cfg 2");
  EXPECT_EQ(sweep[2].name, "CoAMD, cfg 1, γ 0.5");
  EXPECT_EQ(sweep[5].name, "CoAMD, cfg 2, γ 1");
  EXPECT_EQ(sweep[1].generation.flow.guidance_scale, 2.0f);
  EXPECT_EQ(sweep[2].generation.gamma, 0.5f);
  EXPECT_EQ(sweep[5].generation.flow.guidance_scale, 2.0f);
  EXPECT_EQ(eval::generation_variants({"guided"}, {3.0f}, {2.0f}, base)[0].name, "CoAMD");  // one value: no suffix

  EXPECT_THROW(eval::generation_variants({"mar-b"}, {}, {}, base), Error);
  EXPECT_THROW(eval::generation_variants({"guidance"}, {}, {}, base), Error);
  EXPECT_THROW(generate::guidance_weights_by_name("jbmx"), Error);
}

// Every row generates from the same seeds and captions: the w/o MAR row at the model's CFG of an
// ablation run is the single-row unguided run's; another CFG scale and guidance by the joint
// stream change the motions (the fixture's generator is random, so its condition matters).
TEST(EvalAblations, RowsDifferBySamplingAlone) {
  eval::GenerationEvalOptions o = fast_options();
  o.repeats = 1;
  // The fixture's bundle names no scale, so its own is the paper's.
  o.variants = eval::generation_variants({"no-mar", "mar-j"}, {generate::kPaperCfgScale, 1.0f}, {}, o.generation);
  const eval::GenerationEvalReport ablations = eval::evaluate_generation(ctx(), o);
  ASSERT_EQ(ablations.rows.size(), 5u);
  EXPECT_EQ(ablations.rows[1].name, "w/o MAR, cfg 4.5");
  EXPECT_EQ(ablations.rows[4].name, "w/ MAR(J), cfg 1");
  eval::GenerationEvalOptions single = fast_options();
  single.repeats = 1;
  single.generation.guidance = false;
  const eval::GenerationEvalReport unguided = eval::evaluate_generation(ctx(), single);
  ASSERT_EQ(unguided.rows.size(), 2u);
  EXPECT_TRUE(same_scores(ablations.rows[0].scores[0], unguided.rows[0].scores[0]));
  EXPECT_TRUE(same_scores(ablations.rows[1].scores[0], unguided.rows[1].scores[0]));
  for (size_t row = 2; row < 5; ++row)
    EXPECT_FALSE(same_scores(ablations.rows[row].scores[0], unguided.rows[1].scores[0])) << ablations.rows[row].name;
  std::printf("eval generation, 4 rows: %.1f s\n", ablations.seconds);
}

eval::EditEvalOptions edit_options() {
  eval::EditEvalOptions o;
  static_cast<eval::EvalSetOptions&>(o) = fast_options();
  o.repeats = 1;
  o.tasks = {"inpaint", "prefix"};
  return o;
}

// The tasks' rows against the same Real row as generation, and their seams: inpainting a motion of
// L >= 4 tokens has two boundaries, a prefix one; the real motions' seams at those frames.
TEST(EvalEdit, TasksScoresAndSeams) {
  const eval::EditEvalOptions o = edit_options();
  const eval::EditEvalReport report = eval::evaluate_editing(ctx(), o);
  const auto& rows = report.table.rows;
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].name, "Real");
  EXPECT_EQ(rows[1].name, "Temporal inpainting");
  EXPECT_EQ(rows[2].name, "Prefix");

  eval::EvalSet set(ctx(), o, "test");
  const uint64_t seed = ops::philox::derive_seed(o.seed, 0);
  const eval::Features text = set.embed_captions(set.draw_captions(seed));
  EXPECT_TRUE(same_scores(rows[0].scores[0], set.score(text, set.real_embedding(), seed)));
  for (size_t t = 1; t < rows.size(); ++t) {
    EXPECT_GT(rows[t].scores[0].fid, 0.0);  // random networks change the edited part
    EXPECT_LE(rows[t].scores[0].matching.r_precision[2], 1.0);
  }

  const int n = set.size();
  ASSERT_EQ(report.seams.size(), 2u);
  EXPECT_EQ(report.seams[0].seams, 2 * n);
  EXPECT_EQ(report.seams[1].seams, n);
  for (size_t t = 0; t < 2; ++t) {
    eval::SeamJump want;
    for (const data::Motion& m : set.real()) {
      const int L = m.frames / 4;
      for (int l : t == 0 ? std::vector<int>{L / 4, L - L / 4} : std::vector<int>{L / 2}) {
        const eval::SeamJump j = eval::seam_jump(m, 4 * l, set.fps());
        want.position += j.position / report.seams[t].seams;
        want.velocity += j.velocity / report.seams[t].seams;
      }
    }
    EXPECT_NEAR(report.seams[t].real.position, want.position, 1e-9);
    EXPECT_NEAR(report.seams[t].real.velocity, want.velocity, 1e-9);
    ASSERT_EQ(report.seams[t].edited.size(), 1u);
    EXPECT_GT(report.seams[t].edited[0].position, 0.0);
    EXPECT_TRUE(std::isfinite(report.seams[t].edited[0].velocity));
  }
  std::printf("eval edit, 2 tasks: %.1f s\n", report.table.seconds);
}

// A batch of edits: each keeps its motion's kept frames exactly, and the first is the single edit.
TEST(EvalEdit, BatchedEditsKeepTheirFramesAndMatchOneByOne) {
  const generate::LoadedModels models = generate::load_bundle(ctx(), generate::bundle_in(fixture().bundle));
  eval::EvalSet set(ctx(), edit_options(), "test");
  const data::Motion &a = set.real()[0], &b = set.real()[1];
  generate::GenerateOptions g = fast_options().generation;
  g.seed = 9;
  const auto mask_a = generate::edit_tokens(generate::EditMode::inpaint, a.frames / 4);
  const auto mask_b = generate::edit_tokens(generate::EditMode::suffix, b.frames / 4);
  const auto batch = generate::edit_motions(ctx(), models.models(), {{&a, "a person walks", mask_a}, {&b, "a person jumps", mask_b}}, g);
  ASSERT_EQ(batch.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const data::Motion& given = i == 0 ? a : b;
    const auto& mask = i == 0 ? mask_a : mask_b;
    for (int t = 0; t < given.frames; ++t)
      if (!mask[size_t(t / 4)])
        for (int d = 0; d < 66; ++d) ASSERT_EQ(batch[i].motion.xyz[size_t(t) * 66 + d], given.xyz[size_t(t) * 66 + d]) << i << " " << t;
  }
  const generate::EditResult one = generate::edit_motion(ctx(), models.models(), a, "a person walks", mask_a, g);
  expect_nmse(to_doubles(batch[0].motion.xyz), to_doubles(one.motion.xyz), 1e-8, "batched edit");
}

struct Cli {
  std::string coamd = std::string(COAMD_BINARY_DIR) + "/coamd";
  std::string common = " --data '" + fixture().data + "' --evaluator '" + fixture().evaluator + "' --model '" +
                       fixture().bundle + "' --repeats 1 --batch 4 --steps 2 --ode-steps 2";
  int run(const std::string& args, const std::string& out) const {
    return std::system(("'" + coamd + "' " + args + " > '" + out + "' 2>/dev/null").c_str());
  }
};

TEST(EvalCli, GenerationRowsAndSweeps) {
  const Cli cli;
  if (!fs::exists(cli.coamd)) GTEST_SKIP() << "no CLI at " << cli.coamd;
  const std::string out = (fixture().dir.path() / "rows.md").string(), json = (fixture().dir.path() / "rows.json").string();
  ASSERT_EQ(cli.run("eval generation" + cli.common + " --rows no-mar,mar-j --cfg 1,2 --json '" + json + "'", out), 0);
  const std::string table = io::read_file(out);
  for (const char* row : {"| Real |", "| w/o MAR, cfg 1 |", "| w/o MAR, cfg 2 |", "| w/ MAR(J), cfg 1 |", "| w/ MAR(J), cfg 2 |"})
    EXPECT_NE(table.find(row), std::string::npos) << row << "\n" << table;
  const auto j = nlohmann::json::parse(io::read_file(json));
  ASSERT_EQ(j.at("rows").size(), 5u);
  EXPECT_EQ(j.at("rows")[4].at("name"), "w/ MAR(J), cfg 2");
  EXPECT_NE(j.at("command").get<std::string>().find("--rows no-mar,mar-j"), std::string::npos);
  // Bad rows are errors before anything runs, and write nothing.
  const std::string bad = (fixture().dir.path() / "bad.json").string();
  EXPECT_NE(cli.run("eval generation" + cli.common + " --rows no-mar,bogus --json '" + bad + "'", out), 0);
  EXPECT_NE(cli.run("eval generation" + cli.common + " --rows once --no-guidance --json '" + bad + "'", out), 0);
  EXPECT_FALSE(fs::exists(bad));
}

TEST(EvalCli, EditTableSeamsAndJson) {
  const Cli cli;
  if (!fs::exists(cli.coamd)) GTEST_SKIP() << "no CLI at " << cli.coamd;
  const std::string out = (fixture().dir.path() / "edit.md").string(), json = (fixture().dir.path() / "edit.json").string();
  ASSERT_EQ(cli.run("eval edit" + cli.common + " --tasks suffix,outpaint --json '" + json + "'", out), 0);
  const std::string table = io::read_file(out);
  for (const char* row : {"| Real |", "| Suffix |", "| Temporal outpainting |", "| Seams | boundaries |", "Foot skating"})
    EXPECT_NE(table.find(row), std::string::npos) << row << "\n" << table;
  const auto j = nlohmann::json::parse(io::read_file(json));
  ASSERT_EQ(j.at("rows").size(), 3u);
  ASSERT_EQ(j.at("seams").size(), 2u);
  EXPECT_EQ(j.at("seams")[0].at("name"), "Suffix");
  EXPECT_GT(j.at("seams")[1].at("boundaries").get<int>(), 0);
  EXPECT_EQ(j.at("checkpoints").at("ae").at("sha256"), io::sha256_hex(io::read_file(fixture().bundle + "/ae.safetensors")));
  EXPECT_NE(cli.run("eval edit" + cli.common + " --tasks inpaint,middle --json '" + json + ".bad'", out), 0);
  EXPECT_FALSE(fs::exists(json + ".bad"));
}

TEST(EvalCli, RecognitionRetrievalAndAeTables) {
  const Cli cli;
  if (!fs::exists(cli.coamd)) GTEST_SKIP() << "no CLI at " << cli.coamd;
  const std::string recognizer = fixture().bundle + "/recognizer.safetensors";
  const std::string args = " --data '" + fixture().data + "' --ckpt '" + recognizer + "' --batch 4";
  const std::string out = (fixture().dir.path() / "mar.md").string(), json = (fixture().dir.path() / "mar.json").string();
  ASSERT_EQ(cli.run("eval recognition" + args + " --json '" + json + "'", out), 0);
  std::string table = io::read_file(out);
  EXPECT_NE(table.find("| Modality | Top-1 accuracy |"), std::string::npos) << table;
  EXPECT_NE(table.find("| J+B+M |"), std::string::npos) << table;
  auto j = nlohmann::json::parse(io::read_file(json));
  EXPECT_EQ(j.at("checkpoints").at("recognizer").at("sha256"), io::sha256_hex(io::read_file(recognizer)));
  EXPECT_TRUE(j.at("recognition").contains("top1_fused"));
  ASSERT_EQ(cli.run("eval retrieval" + args + " --json '" + json + "'", out), 0);
  table = io::read_file(out);
  EXPECT_NE(table.find("| | text->motion R@1 | R@2 | R@3 | R@5 | R@10 | motion->text R@1 |"), std::string::npos) << table;
  EXPECT_NE(table.find("| batches of 4 |"), std::string::npos) << table;
  j = nlohmann::json::parse(io::read_file(json));
  EXPECT_EQ(j.at("retrieval").at("text_to_motion_all").size(), 5u);
  // Over a split of at most 10 clips every text finds its motion among the first 10.
  ASSERT_LE(j.at("clips").get<int>(), 10);
  EXPECT_EQ(j.at("retrieval").at("text_to_motion_all")[4].get<double>(), 1.0);
  EXPECT_NE(j.at("command").get<std::string>().find("eval retrieval"), std::string::npos);

  const std::string ae = fixture().bundle + "/ae.safetensors";
  ASSERT_EQ(cli.run("eval ae --data '" + fixture().data + "' --ckpt '" + ae + "' --limit 4 --json '" + json + "'", out), 0);
  j = nlohmann::json::parse(io::read_file(json));
  EXPECT_EQ(j.at("checkpoints").at("ae").at("sha256"), io::sha256_hex(io::read_file(ae)));
  EXPECT_GT(j.at("mpjpe_mm").get<double>(), 0.0);
  EXPECT_EQ(j.at("per_joint_mm").size(), 22u);
}

}  // namespace
}  // namespace coamd::test
