// `coamd eval generation` (issue 12; paper section 4, table 1; model-spec 6.1): the T2M protocol on
// a split's captions and lengths with the evaluator of train/evaluator_trainer.h, independent of
// the recognizer that guides generation.
//
// Every entry of the split is one sample: its motion from its first frame, at most 196 frames,
// rounded down to whole tokens of 4 frames, and that length given to the generator. Motions are
// padded to the longer of the evaluator's training length and the longest sample. Repetition r
// (of `repeats`, seeds derived from `seed` and r): one random caption per entry; the bundle
// generates a motion for each (generation seeds derived from r and the batch); the evaluator
// embeds captions, real and generated motions (normalised with the evaluator's own statistics);
// eval::generation_scores scores the generated row and the "Real" row (the real motions paired
// with the same captions), and the physical plausibility of both sets is measured. The report is
// the mean and 95 % interval of every score over the repetitions. MultiModality (off by default,
// as in CoAMD's config): with multimodality_prompts = P > 0, each repetition also generates
// kMultimodalityGenerations for each of its first P captions and scores their spread
// (eval::multimodality, kMultimodalityPairs pairs per prompt).
// Ablations (tables 7 and 8): several generated rows (generation_variants), each generating from
// the same seeds and captions, so that rows differ by their sampling options alone.
//
// Physical plausibility (eval/kinematics.h's definitions, 20 fps, metres, floor y = 0):
//   skating       share of low foot-joint frame steps (toe or ankle within kSkateHeight = 2 cm of
//                 its lowest height in the clip) sliding faster than kSkateSpeed = 0.2 m/s
//   penetration   share of frames with a joint below -kFloorTolerance = -1 cm
//   floating      share of frames whose lowest joint is above kFloatHeight = 5 cm
//   jerk          mean over joints and frames of |third difference of positions| * fps^3, m/s^3
//   bone variation mean over clips of the largest (max - min) length of a bone within the clip, m
#pragma once

#include <cstdint>
#include <iosfwd>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "data/dataset.h"
#include "data/normalization.h"
#include "eval/metrics.h"
#include "generate/bundle.h"
#include "generate/generate.h"
#include "models/evaluator.h"
#include "runtime/context.h"
#include "text/caption_features.h"
#include "train/evaluator_checkpoint.h"

namespace coamd::eval {

// Evaluator embeddings in batches of `batch`: motions (joint positions in metres; each cut to a
// whole number of 4-frame steps, at least one, at most pad_to frames) zero-padded to pad_to frames
// (a multiple of 4; train::EvaluatorCheckpoint::max_frames: the padding is seen by the movement
// encoder, so it must not vary with a batch's members), and captions.
Features embed_evaluator_motions(Context& ctx, models::Evaluator& evaluator, const data::NormStats& stats,
                                 const std::vector<const data::Motion*>& motions, int pad_to, int batch = 32);
Features embed_evaluator_captions(Context& ctx, models::Evaluator& evaluator, const text::WordVectors& words,
                                  const std::vector<const data::Caption*>& captions, int batch = 32);

struct Plausibility {
  double skating = 0, penetration = 0, floating = 0, jerk = 0, bone_variation = 0;
};
// The measures above over a set of motions at `fps`.
Plausibility plausibility(const std::vector<const data::Motion*>& motions, double fps);

struct PlausibilitySummary {
  MeanInterval skating, penetration, floating, jerk, bone_variation;
};
PlausibilitySummary summarise(const std::vector<Plausibility>& repetitions);

inline constexpr int kMultimodalityGenerations = 30, kMultimodalityPairs = 10;

// What every evaluation against a split's real motions takes (`eval generation`, `eval edit`).
struct EvalSetOptions {
  std::string data_dir, evaluator;  // evaluator: a checkpoint of `coamd train evaluator`
  generate::BundleFiles bundle;     // empty paths: the default model's parts
  std::string split = "test";
  int limit = 0;
  std::vector<std::string> held_out_styles;
  int repeats = 20;
  int batch = 32;  // R-precision batches (a smaller split needs a smaller one)
  uint64_t seed = 0;
  generate::GenerateOptions generation;  // guidance on or off, K, CFG...; its seed is ignored
  std::ostream* progress = nullptr;
  // The paper's protocol judges the network's own motions: no clean-up unless asked for.
  EvalSetOptions() { generation.cleanup = false; }
};

// The split's real motions (from each entry's first frame, at most 196 frames, whole 4-frame
// tokens) with their captions, embedded once by the evaluator: what generated motions are scored
// against. Status::invalid_argument for a split of fewer captioned clips than one batch.
class EvalSet {
 public:
  EvalSet(Context& ctx, const EvalSetOptions& options, const std::string& command);
  int size() const { return static_cast<int>(real_.size()); }
  const std::vector<data::Motion>& real() const { return real_; }
  double fps() const { return fps_; }
  // One caption per entry, drawn by `seed`.
  std::vector<const data::Caption*> draw_captions(uint64_t seed) const;
  Features embed_motions(const std::vector<const data::Motion*>& motions);
  Features embed_captions(const std::vector<const data::Caption*>& captions);
  // generation_scores of motion embeddings paired with caption embeddings, against the real ones.
  GenerationScores score(const Features& text, const Features& motion, uint64_t seed) const;
  const Features& real_embedding() const { return real_embedding_; }
  const Plausibility& real_plausibility() const { return real_plausibility_; }

 private:
  Context& ctx_;
  int batch_ = 0, pad_to_ = 0;
  double fps_ = 0;
  train::EvaluatorCheckpoint checkpoint_;
  std::unique_ptr<models::Evaluator> evaluator_;
  std::vector<data::Motion> real_;
  std::vector<std::vector<data::Caption>> captions_;
  Features real_embedding_;
  Plausibility real_plausibility_;
};

// One generated row of the table: its name and how it samples.
struct GenerationVariant {
  std::string name;
  generate::GenerateOptions generation;
};

// The ablation rows of tables 7 and 8 by key, on `base`'s sampling:
//   guided   "CoAMD": base with guidance (J+B+M unless base says otherwise)
//   no-mar   "w/o MAR": no guidance
//   once     "w/o autoregression": one guidance update after the last step
//   mar-j, mar-jb, mar-jm, mar-jbm   "w/ MAR(J)" ...: guidance by those streams
//                                    (generate::guidance_weights_by_name)
// each crossed with every CFG scale of `cfg` and, when guided, every gamma of `gamma` (empty: the
// base's; with more than one value the name says which, e.g. "CoAMD, cfg 2, γ 0.5").
// Status::invalid_argument for an unknown key.
std::vector<GenerationVariant> generation_variants(const std::vector<std::string>& keys, const std::vector<float>& cfg,
                                                   const std::vector<float>& gamma,
                                                   const generate::GenerateOptions& base);
// What --ablations runs: table 8's rows and table 7's stream combinations.
inline const std::vector<std::string> kAblationRows = {"no-mar", "once", "mar-j", "mar-jb", "mar-jm", "mar-jbm"};

struct GenerationEvalOptions : EvalSetOptions {
  // The generated rows; empty: one row of `generation`, "CoAMD" or (unguided) "w/o MAR".
  std::vector<GenerationVariant> variants;
  int multimodality_prompts = 0;  // 0: no MultiModality (the protocol's: 96)
};

struct GenerationEvalRow {
  std::string name;
  std::vector<GenerationScores> scores;    // per repetition
  std::vector<Plausibility> plausibility;  // per repetition
  std::vector<double> multimodality;       // per repetition, generated rows with prompts > 0
  ScoreSummary summary;
  PlausibilitySummary plausibility_summary;
  MeanInterval multimodality_summary;
};

struct GenerationEvalReport {
  int clips = 0, repeats = 0, batch = 0;
  std::vector<GenerationEvalRow> rows;  // "Real", then the generated ones
  int multimodality_prompts = 0;
  double seconds = 0;
};

// Summaries of the rows' repetitions.
void summarise(GenerationEvalReport& report);

GenerationEvalReport evaluate_generation(Context& ctx, const GenerationEvalOptions& options);

// The paper's table-1 layout (metrics.h's markdown_table) and a table of the plausibility measures.
std::string markdown_report(const GenerationEvalReport& report);
// Every row's summary ({"mean", "ci95"} per score) and per-repetition values, and the run's facts.
nlohmann::json json_report(const GenerationEvalReport& report);

}  // namespace coamd::eval
