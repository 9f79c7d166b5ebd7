// `coamd eval generation` (eval/generation_eval.h) on tiny random models and a tiny procedural
// set: the evaluator's embeddings of padded batches against its double reference, the
// plausibility measures on constructed clips, the Real row (FID 0 against itself, independent of
// the generator and of guidance), determinism by seed, and the CLI's table and JSON.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "../models/model_test.h"
#include "constructed_clips.h"
#include "eval_fixture.h"
#include "data/motion_split.h"
#include "eval/generation_eval.h"
#include "io/atomic_file.h"
#include "io/sha256.h"
#include "ops/philox.h"
#include "op_test.h"
#include "ref/evaluator.h"
#include "train/evaluator_checkpoint.h"

namespace coamd::test {
namespace {

namespace fs = std::filesystem;

TEST(GenerationEval, MotionEmbeddingsOfPaddedBatchesMatchReference) {
  const train::EvaluatorCheckpoint c = train::read_evaluator_checkpoint(fixture().evaluator);
  auto evaluator = train::load_evaluator(ctx(), c);
  const data::Motion a = eval::test::standing(13), b = eval::test::two_feet();  // 13: one frame cut
  const eval::Features got = eval::embed_evaluator_motions(ctx(), *evaluator, c.stats, {&a, &b}, kPadTo, 2);
  ref::Mat x = ref::Mat::Zero(2 * kPadTo, 66);
  for (int i = 0; i < 2; ++i) {
    const data::Motion& m = i == 0 ? a : b;
    const int frames = m.frames - m.frames % 4;
    for (int t = 0; t < frames; ++t)
      for (int d = 0; d < 66; ++d) x(i * kPadTo + t, d) = (m.xyz[size_t(t) * 66 + d] - c.stats.mean[d]) / c.stats.std[d];
  }
  const ref::ParamMap params =
      unpack_params(evaluator->params(), to_doubles(download(ctx(), evaluator->params().flat_params())));
  const ref::Mat want = ref::evaluator_motion(c.config, params, x, kPadTo, {12, 40}, false, 0);
  expect_nmse(flat(ref::Mat(got)), flat(want), 1e-9, "motion embeddings");
  // A clip's embedding does not depend on the batch it shares (the padding is fixed).
  const eval::Features alone = eval::embed_evaluator_motions(ctx(), *evaluator, c.stats, {&a}, kPadTo);
  expect_nmse(flat(ref::Mat(alone)), flat(ref::Mat(got.topRows(1))), 1e-12, "alone");
  EXPECT_THROW(eval::embed_evaluator_motions(ctx(), *evaluator, c.stats, {&b}, 36), Error);  // longer than the padding
}

TEST(GenerationEval, PlausibilityOfConstructedClips) {
  const data::Motion still = eval::test::standing(20);
  const eval::Plausibility p = eval::plausibility({&still}, eval::test::kFps);
  EXPECT_EQ(p.skating, 0.0);
  EXPECT_EQ(p.penetration, 0.0);
  EXPECT_EQ(p.floating, 0.0);
  EXPECT_NEAR(p.jerk, 0.0, 1e-9);
  EXPECT_NEAR(p.bone_variation, 0.0, 1e-9);
  data::Motion sunk = still, lifted = still;
  for (size_t i = 1; i < still.xyz.size(); i += 3) sunk.xyz[i] -= 0.1f, lifted.xyz[i] += 0.2f;
  EXPECT_EQ(eval::plausibility({&sunk}, eval::test::kFps).penetration, 1.0);
  EXPECT_EQ(eval::plausibility({&lifted}, eval::test::kFps).floating, 1.0);
  EXPECT_EQ(eval::plausibility({&still, &lifted}, eval::test::kFps).floating, 0.5);  // pooled over frames
  const data::Motion sliding = eval::test::two_feet();  // the right foot slides 0.4 m/s for 5 frames
  EXPECT_GT(eval::plausibility({&sliding}, eval::test::kFps).skating, 0.0);
}

TEST(GenerationEval, RealRowScoresTheTestSetAgainstItself) {
  const eval::GenerationEvalOptions o = fast_options();
  const eval::GenerationEvalReport guided = eval::evaluate_generation(ctx(), o);
  ASSERT_EQ(guided.rows.size(), 2u);
  EXPECT_EQ(guided.rows[0].name, "Real");
  EXPECT_EQ(guided.rows[1].name, "CoAMD");
  EXPECT_GE(guided.clips, 4);
  for (const eval::GenerationEvalRow& row : guided.rows) {
    ASSERT_EQ(row.scores.size(), 2u);
    for (const eval::GenerationScores& s : row.scores) {
      EXPECT_EQ(s.matching.samples, guided.clips - guided.clips % 4);
      EXPECT_LE(s.matching.r_precision[0], s.matching.r_precision[1]);
      EXPECT_LE(s.matching.r_precision[1], s.matching.r_precision[2]);
      EXPECT_LE(s.matching.r_precision[2], 1.0);
      EXPECT_GT(s.diversity, 0.0);
    }
  }
  for (const eval::GenerationScores& s : guided.rows[0].scores) EXPECT_NEAR(s.fid, 0.0, 1e-6);
  EXPECT_GT(guided.rows[1].summary.fid.mean, 1e-3);  // random networks do not reproduce the test set
  EXPECT_EQ(guided.rows[0].plausibility_summary.skating.ci95, 0.0);  // the same real clips each time

  // The Real row depends on the captions, the evaluator and the seed only: the same without
  // guidance; the generated row changes, and the whole report repeats with the seed.
  eval::GenerationEvalOptions plain = o;
  plain.generation.guidance = false;
  plain.multimodality_prompts = 2;
  const eval::GenerationEvalReport unguided = eval::evaluate_generation(ctx(), plain);
  EXPECT_EQ(unguided.rows[1].name, "w/o MAR");
  EXPECT_TRUE(guided.rows[1].multimodality.empty());
  ASSERT_EQ(unguided.rows[1].multimodality.size(), 2u);
  for (double mm : unguided.rows[1].multimodality) EXPECT_GT(mm, 0.0);  // 30 seeds, 30 different motions
  const auto same_scores = [](const eval::GenerationScores& a, const eval::GenerationScores& b) {
    return a.matching.r_precision == b.matching.r_precision && a.matching.mm_dist == b.matching.mm_dist &&
           a.fid == b.fid && a.diversity == b.diversity && a.clip_score == b.clip_score;
  };
  for (int r = 0; r < 2; ++r) {
    EXPECT_TRUE(same_scores(guided.rows[0].scores[r], unguided.rows[0].scores[r])) << r;
    EXPECT_FALSE(same_scores(guided.rows[1].scores[r], unguided.rows[1].scores[r])) << r;
  }
  std::printf("eval generation: %.1f s guided, %.1f s unguided\n", guided.seconds, unguided.seconds);
  const eval::GenerationEvalReport again = eval::evaluate_generation(ctx(), plain);
  for (int row = 0; row < 2; ++row)
    for (int r = 0; r < 2; ++r) EXPECT_TRUE(same_scores(again.rows[row].scores[r], unguided.rows[row].scores[r]));
  EXPECT_EQ(again.rows[1].multimodality, unguided.rows[1].multimodality);
}

// The Real row recomputed from the split alone: with one caption per clip (a copy of the set whose
// caption files keep their first line) nothing is drawn but the shuffles, so the double
// reference evaluator on each clip at its own length and eval::generation_scores with the
// repetition's seed must give the row's scores.
TEST(GenerationEval, RealRowMatchesTheReferenceEvaluatorOnTheSplit) {
  const fs::path dir = fixture().dir.path() / "one-caption";
  fs::copy(fixture().data, dir, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  for (const auto& file : fs::directory_iterator(dir / "texts")) {
    const std::string text = io::read_file(file.path().string());
    io::write_file_atomic(file.path().string(), text.substr(0, text.find('\n') + 1));
  }
  eval::GenerationEvalOptions o = fast_options();
  o.data_dir = dir.string();
  o.generation.guidance = false;
  const eval::GenerationEvalReport report = eval::evaluate_generation(ctx(), o);

  const train::EvaluatorCheckpoint c = train::read_evaluator_checkpoint(o.evaluator);
  const auto evaluator = train::load_evaluator(ctx(), c);
  const ref::ParamMap params =
      unpack_params(evaluator->params(), to_doubles(download(ctx(), evaluator->params().flat_params())));
  const data::Dataset test = data::load_motion_split(o.data_dir, "test", 0);
  const int n = static_cast<int>(test.entries.size()), E = c.config.embedding;
  ASSERT_EQ(n, report.clips);
  eval::Features text(n, E), real(n, E);
  for (int i = 0; i < n; ++i) {
    const data::Entry& e = test.entries[size_t(i)];
    ASSERT_EQ(e.captions.size(), 1u);
    const int frames = std::min(e.frames, 196) / 4 * 4;
    ASSERT_LE(frames, kPadTo);
    ref::Mat x = ref::Mat::Zero(kPadTo, 66);
    for (int t = 0; t < frames; ++t)
      for (int d = 0; d < 66; ++d) {
        const float v = test.clips[size_t(e.clip)].at(e.start + t, 0)[d];
        x(t, d) = (double(v) - c.stats.mean[size_t(d)]) / c.stats.std[size_t(d)];
      }
    real.row(i) = ref::evaluator_motion(c.config, params, x, kPadTo, {frames}, false, 0).row(0);
    const text::CaptionFeatures f = text::caption_features(c.words, {&e.captions[0]});
    const auto rows = [](const std::vector<float>& v, int64_t cols) {
      return ref::Mat(Eigen::Map<const Eigen::MatrixXf>(v.data(), cols, int64_t(v.size()) / cols).transpose().cast<double>());
    };
    text.row(i) = ref::evaluator_text(c.config, params, rows(f.words, c.config.word), rows(f.pos, c.config.pos), f.lengths).row(0);
  }
  for (int r = 0; r < o.repeats; ++r) {
    SCOPED_TRACE("repetition " + std::to_string(r));
    const eval::GenerationScores want =
        eval::generation_scores(text, real, real, o.batch, ops::philox::derive_seed(o.seed, uint64_t(r)));
    const eval::GenerationScores& got = report.rows[0].scores[size_t(r)];
    EXPECT_EQ(got.matching.r_precision, want.matching.r_precision);
    EXPECT_NEAR(got.matching.mm_dist, want.matching.mm_dist, 1e-5 * want.matching.mm_dist);
    EXPECT_NEAR(got.diversity, want.diversity, 1e-5 * want.diversity);
    EXPECT_NEAR(got.clip_score, want.clip_score, 1e-5);
  }
}

TEST(GenerationEval, BadInputIsAClearError) {
  eval::GenerationEvalOptions o = fast_options();
  o.batch = 64;  // more than the test split holds
  EXPECT_THROW(eval::evaluate_generation(ctx(), o), Error);
  o = fast_options();
  o.multimodality_prompts = 1000;  // more prompts than clips
  EXPECT_THROW(eval::evaluate_generation(ctx(), o), Error);
  o = fast_options();
  o.evaluator = fixture().bundle + "/ae.safetensors";
  try {
    eval::evaluate_generation(ctx(), o);
    ADD_FAILURE() << "an autoencoder is no evaluator";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::format_error);
    EXPECT_NE(std::string(e.what()).find("ae.safetensors"), std::string::npos) << e.what();
  }
}

TEST(GenerationEval, CliPrintsTheTablesAndWritesJson) {
  const std::string coamd = std::string(COAMD_BINARY_DIR) + "/coamd";
  if (!fs::exists(coamd)) GTEST_SKIP() << "no CLI at " << coamd;
  const std::string out = (fixture().dir.path() / "table.md").string(), json = (fixture().dir.path() / "r.json").string();
  const std::string command = "'" + coamd + "' eval generation --data '" + fixture().data + "' --evaluator '" +
                              fixture().evaluator + "' --model '" + fixture().bundle +
                              "' --repeats 2 --batch 4 --steps 2 --ode-steps 2 --no-guidance --multimodality 1 --json '" + json + "' > '" +
                              out + "' 2>/dev/null";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  const std::string table = io::read_file(out);
  EXPECT_NE(table.find("| | R-precision top-1 | top-2 | top-3 | FID | MM-Dist | Diversity | CLIP-score |"), std::string::npos)
      << table;
  EXPECT_NE(table.find("| Real |"), std::string::npos) << table;
  EXPECT_NE(table.find("| w/o MAR |"), std::string::npos) << table;
  EXPECT_NE(table.find("Foot skating"), std::string::npos) << table;
  const auto j = nlohmann::json::parse(io::read_file(json));
  ASSERT_EQ(j.at("rows").size(), 2u);
  EXPECT_EQ(j.at("rows")[0].at("name"), "Real");
  EXPECT_EQ(j.at("rows")[0].at("repetitions").size(), 2u);
  EXPECT_NEAR(j.at("rows")[0].at("fid").at("mean").get<double>(), 0.0, 1e-6);
  EXPECT_EQ(j.at("repeats"), 2);
  EXPECT_EQ(j.at("rows")[1].at("multimodality").at("repetitions").size(), 2u);
  EXPECT_EQ(j.at("multimodality").at("prompts"), 1);
  EXPECT_NE(table.find("| MultiModality (1 prompts x 30 generations) | |"), std::string::npos) << table;
  EXPECT_NE(j.at("command").get<std::string>().find("--no-guidance"), std::string::npos);
  // The checkpoints by path and SHA-256 (sha256sum's digest; test_io checks the function).
  const auto& files = j.at("checkpoints");
  EXPECT_EQ(files.at("evaluator").at("sha256"), io::sha256_hex(io::read_file(fixture().evaluator)));
  EXPECT_EQ(files.at("generator").at("path"), fixture().bundle + "/generator.safetensors");
  EXPECT_EQ(files.at("generator").at("sha256"), io::sha256_hex(io::read_file(fixture().bundle + "/generator.safetensors")));
  EXPECT_EQ(j.at("model"), fixture().bundle);
}

}  // namespace
}  // namespace coamd::test
