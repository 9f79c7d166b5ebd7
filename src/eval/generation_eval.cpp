#include "eval/generation_eval.h"

#include <algorithm>
#include <cmath>
#include <cctype>
#include <chrono>
#include <ostream>
#include <random>

#include "data/motion_split.h"
#include "eval/kinematics.h"
#include "ops/philox.h"
#include "runtime/error.h"
#include "train/evaluator_checkpoint.h"

namespace coamd::eval {
namespace {

constexpr int kUnit = models::EvaluatorConfig::kUnitLength;
constexpr int kMaxFrames = 196;

Features to_features(const std::vector<float>& values, int rows, int cols) {
  return Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(values.data(), rows,
                                                                                                 cols)
      .cast<double>();
}

// Rows [begin, end) of the batches of `batch` over n items.
template <class F>
Features in_batches(int n, int batch, int cols, F&& embed) {
  require(batch >= 1, "evaluator embeddings: the batch must be positive");
  Features out(n, cols);
  for (int begin = 0; begin < n; begin += batch) {
    const int end = std::min(n, begin + batch);
    out.middleRows(begin, end - begin) = to_features(embed(begin, end), end - begin, cols);
  }
  return out;
}

MeanInterval over(const std::vector<Plausibility>& reps, double Plausibility::*field) {
  std::vector<double> values;
  for (const Plausibility& p : reps) values.push_back(p.*field);
  return mean_ci95(values);
}

nlohmann::json interval_json(const MeanInterval& m) { return {{"mean", m.mean}, {"ci95", m.ci95}}; }

}  // namespace

Features embed_evaluator_motions(Context& ctx, models::Evaluator& evaluator, const data::NormStats& stats,
                                 const std::vector<const data::Motion*>& motions, int pad_to, int batch) {
  const int C = evaluator.config().motion_dim, frames = pad_to;
  require(frames >= kUnit && frames % kUnit == 0,
          "evaluator embeddings: padding to " + std::to_string(frames) + " frames, not a positive multiple of 4");
  return in_batches(static_cast<int>(motions.size()), batch, evaluator.config().embedding, [&](int begin, int end) {
    std::vector<int> lengths;
    for (int i = begin; i < end; ++i) {
      const data::Motion& m = *motions[size_t(i)];
      require(m.joints * 3 == C, "evaluator embeddings: motion " + std::to_string(i) + " has " +
                                     std::to_string(m.joints) + " joints, the evaluator " + std::to_string(C / 3));
      require(m.frames >= kUnit, "evaluator embeddings: motion " + std::to_string(i) + " has " +
                                     std::to_string(m.frames) + " frames, fewer than " + std::to_string(kUnit));
      lengths.push_back(std::min(m.frames - m.frames % kUnit, frames));
      require(m.frames < frames + kUnit, "evaluator embeddings: motion " + std::to_string(i) + " has " +
                                             std::to_string(m.frames) + " frames, more than the padding's " +
                                             std::to_string(frames));
    }
    std::vector<float> x(size_t(end - begin) * frames * C, 0.0f);
    for (int i = begin; i < end; ++i) {
      float* row = x.data() + size_t(i - begin) * frames * C;
      std::copy_n(motions[size_t(i)]->xyz.begin(), size_t(lengths[size_t(i - begin)]) * C, row);
      data::normalize(stats, row, lengths[size_t(i - begin)]);
    }
    return download(ctx, evaluator.encode_motion(x, frames, lengths, false, 0));
  });
}

Features embed_evaluator_captions(Context& ctx, models::Evaluator& evaluator, const text::WordVectors& words,
                                  const std::vector<const data::Caption*>& captions, int batch) {
  return in_batches(static_cast<int>(captions.size()), batch, evaluator.config().embedding, [&](int begin, int end) {
    const text::CaptionFeatures f =
        text::caption_features(words, {captions.begin() + begin, captions.begin() + end});
    return download(ctx, evaluator.encode_text(f.words, f.pos, f.tokens, f.lengths));
  });
}

Plausibility plausibility(const std::vector<const data::Motion*>& motions, double fps) {
  KinematicsPool pool;
  for (const data::Motion* m : motions) pool.add(clip_kinematics(*m, fps));
  Plausibility p;
  const auto share = [](double part, double whole) { return whole > 0 ? part / whole : 0.0; };
  p.skating = share(double(std::count_if(pool.skate_speeds.begin(), pool.skate_speeds.end(),
                                         [](double v) { return v > kSkateSpeed; })),
                    double(pool.skate_speeds.size()));
  p.penetration = share(double(pool.penetrating_frames), double(pool.frames));
  p.floating = share(double(pool.floating_frames), double(pool.frames));
  double jerk = 0;
  size_t samples = 0;
  for (const std::vector<double>& joint : pool.jerk) {
    for (double v : joint) jerk += v;
    samples += joint.size();
  }
  p.jerk = share(jerk, double(samples));
  for (double v : pool.bone_variations) p.bone_variation += v;
  p.bone_variation = share(p.bone_variation, double(pool.bone_variations.size()));
  return p;
}

PlausibilitySummary summarise(const std::vector<Plausibility>& reps) {
  return {over(reps, &Plausibility::skating), over(reps, &Plausibility::penetration),
          over(reps, &Plausibility::floating), over(reps, &Plausibility::jerk),
          over(reps, &Plausibility::bone_variation)};
}

EvalSet::EvalSet(Context& ctx, const EvalSetOptions& o, const std::string& name)
    : ctx_(ctx), batch_(o.batch), checkpoint_(train::read_evaluator_checkpoint(o.evaluator)) {
  require(o.repeats >= 1, name + ": --repeats must be at least 1");
  require(o.batch >= 2, name + ": the R-precision batch must hold at least 2 samples");
  const data::Dataset dataset = data::load_motion_split(o.data_dir, o.split, o.limit, o.held_out_styles);
  require(dataset.skeleton && dataset.skeleton->num_joints() * 3 == checkpoint_.config.motion_dim,
          name + ": the skeleton of '" + o.data_dir + "' does not have the evaluator's joints");
  // The real motions and their lengths, fixed over the repetitions.
  for (const data::Entry& e : dataset.entries) {
    const int frames = std::min(e.frames, kMaxFrames);
    if (e.captions.empty() || frames < kUnit) continue;
    data::Motion m;
    m.frames = frames - frames % kUnit;
    m.joints = dataset.skeleton->num_joints();
    const data::Motion& clip = dataset.clips[size_t(e.clip)];
    m.xyz.assign(clip.at(e.start, 0), clip.at(e.start, 0) + size_t(m.frames) * m.joints * 3);
    real_.push_back(std::move(m));
    captions_.push_back(e.captions);
  }
  require(size() >= o.batch, name + ": split '" + o.split + "' of '" + o.data_dir + "' has " + std::to_string(size()) +
                                 " captioned clips, fewer than one R-precision batch of " + std::to_string(o.batch));
  evaluator_ = train::load_evaluator(ctx, checkpoint_);
  std::vector<const data::Motion*> real_ptrs;
  for (const data::Motion& m : real_) real_ptrs.push_back(&m);
  pad_to_ = checkpoint_.max_frames;
  for (const data::Motion& m : real_) pad_to_ = std::max(pad_to_, m.frames);
  fps_ = dataset.skeleton->fps;
  real_embedding_ = embed_motions(real_ptrs);
  real_plausibility_ = plausibility(real_ptrs, fps_);
}

std::vector<const data::Caption*> EvalSet::draw_captions(uint64_t seed) const {
  std::mt19937_64 rng(seed);
  std::vector<const data::Caption*> captions;
  for (const std::vector<data::Caption>& c : captions_) captions.push_back(&c[rng() % c.size()]);
  return captions;
}

Features EvalSet::embed_motions(const std::vector<const data::Motion*>& motions) {
  return embed_evaluator_motions(ctx_, *evaluator_, checkpoint_.stats, motions, pad_to_);
}

Features EvalSet::embed_captions(const std::vector<const data::Caption*>& captions) {
  return embed_evaluator_captions(ctx_, *evaluator_, checkpoint_.words, captions);
}

GenerationScores EvalSet::score(const Features& text, const Features& motion, uint64_t seed) const {
  return generation_scores(text, motion, real_embedding_, batch_, seed);
}

std::vector<GenerationVariant> generation_variants(const std::vector<std::string>& keys, const std::vector<float>& cfg,
                                                   const std::vector<float>& gamma,
                                                   const generate::GenerateOptions& base) {
  const std::vector<float> scales = cfg.empty() ? std::vector<float>{base.flow.guidance_scale} : cfg;
  const std::vector<float> gammas = gamma.empty() ? std::vector<float>{base.gamma} : gamma;
  const auto number = [](float v) {
    if (std::isnan(v)) return std::string("the model's");  // generate::cfg_scale's own scale
    char text[32];
    std::snprintf(text, sizeof text, "%g", double(v));
    return std::string(text);
  };
  std::vector<GenerationVariant> rows;
  for (const std::string& key : keys) {
    GenerationVariant row{"", base};
    generate::GenerateOptions& g = row.generation;
    g.guidance = key != "no-mar";
    g.guidance_at_end = key == "once" || (key == "guided" && base.guidance_at_end);
    if (key == "guided") {
      row.name = "CoAMD";
    } else if (key == "no-mar") {
      row.name = "w/o MAR";
    } else if (key == "once") {
      row.name = "w/o autoregression";
    } else {
      require(key.rfind("mar-", 0) == 0,
              "eval generation: unknown row '" + key + "' (guided, no-mar, once, mar-j, mar-jb, mar-jm, mar-jbm)");
      const std::string streams = key.substr(4);
      g.weights = generate::guidance_weights_by_name(streams);
      std::string label;
      for (char c : streams) label += std::string(label.empty() ? "" : "+") + char(std::toupper(c));
      row.name = "w/ MAR(" + label + ")";
    }
    for (float s : scales)
      for (size_t k = 0; k < (g.guidance ? gammas.size() : 1); ++k) {
        GenerationVariant v = row;
        v.generation.flow.guidance_scale = s;
        if (scales.size() > 1) v.name += ", cfg " + number(s);
        if (g.guidance) {
          v.generation.gamma = gammas[k];
          if (gammas.size() > 1) v.name += ", γ " + number(gammas[k]);
        }
        rows.push_back(std::move(v));
      }
  }
  return rows;
}

void summarise(GenerationEvalReport& report) {
  for (GenerationEvalRow& row : report.rows) {
    row.summary = summarise(row.scores);
    row.plausibility_summary = summarise(row.plausibility);
    if (!row.multimodality.empty()) row.multimodality_summary = mean_ci95(row.multimodality);
  }
}

GenerationEvalReport evaluate_generation(Context& ctx, const GenerationEvalOptions& o) {
  const std::string name = "eval generation";
  const auto start = std::chrono::steady_clock::now();
  EvalSet set(ctx, o, name);
  const int n = set.size();
  require(o.multimodality_prompts >= 0 && o.multimodality_prompts <= n,
          name + ": MultiModality prompts must be in [0, " + std::to_string(n) + "], got " +
              std::to_string(o.multimodality_prompts));
  const std::vector<GenerationVariant> variants =
      !o.variants.empty() ? o.variants
                          : std::vector<GenerationVariant>{{o.generation.guidance ? "CoAMD" : "w/o MAR", o.generation}};
  generate::LoadedModels models = generate::load_bundle(ctx, o.bundle);

  GenerationEvalReport report;
  report.clips = n;
  report.repeats = o.repeats;
  report.batch = o.batch;
  report.multimodality_prompts = o.multimodality_prompts;
  report.rows.push_back({"Real", {}, {}, {}, {}, {}, {}});
  for (const GenerationVariant& v : variants) report.rows.push_back({v.name, {}, {}, {}, {}, {}, {}});
  constexpr int kGenerateBatch = 32;
  // Generations of the requests in batches, each batch's seed derived from `seed` and its index.
  const auto generate_all = [&](const generate::GenerateOptions& options, const std::vector<generate::Request>& requests,
                                uint64_t seed) {
    std::vector<data::Motion> motions;
    for (size_t begin = 0; begin < requests.size(); begin += kGenerateBatch) {
      generate::GenerateOptions g = options;
      g.seed = ops::philox::derive_seed(seed, 1 + begin / kGenerateBatch);
      const std::vector<generate::Request> part(requests.begin() + long(begin),
                                                requests.begin() + long(std::min(requests.size(), begin + kGenerateBatch)));
      for (generate::Sample& s : generate::generate(ctx, models.models(), part, g)) motions.push_back(std::move(s.motion));
    }
    return motions;
  };
  for (int r = 0; r < o.repeats; ++r) {
    if (o.progress) *o.progress << name << ": repetition " << r + 1 << "/" << o.repeats << std::endl;
    const uint64_t seed = ops::philox::derive_seed(o.seed, uint64_t(r));
    const std::vector<const data::Caption*> captions = set.draw_captions(seed);
    std::vector<generate::Request> requests, repeated;
    for (int i = 0; i < n; ++i) requests.push_back({captions[size_t(i)]->text, set.real()[size_t(i)].frames / kUnit, {}, {}});
    for (int p = 0; p < o.multimodality_prompts; ++p) repeated.insert(repeated.end(), kMultimodalityGenerations, requests[size_t(p)]);
    const Features text = set.embed_captions(captions);
    report.rows[0].scores.push_back(set.score(text, set.real_embedding(), seed));
    report.rows[0].plausibility.push_back(set.real_plausibility());
    // Every row generates from the same seeds, so rows differ by their sampling options alone.
    for (size_t v = 0; v < variants.size(); ++v) {
      GenerationEvalRow& row = report.rows[v + 1];
      const std::vector<data::Motion> generated = generate_all(variants[v].generation, requests, seed);
      std::vector<const data::Motion*> generated_ptrs;
      for (const data::Motion& m : generated) generated_ptrs.push_back(&m);
      row.scores.push_back(set.score(text, set.embed_motions(generated_ptrs), seed));
      row.plausibility.push_back(plausibility(generated_ptrs, set.fps()));
      if (o.multimodality_prompts == 0) continue;
      const std::vector<data::Motion> spread =
          generate_all(variants[v].generation, repeated, ops::philox::derive_seed(seed, 1u << 20));
      std::vector<const data::Motion*> spread_ptrs;
      for (const data::Motion& m : spread) spread_ptrs.push_back(&m);
      row.multimodality.push_back(multimodality(set.embed_motions(spread_ptrs), kMultimodalityGenerations,
                                                kMultimodalityPairs, ops::philox::derive_seed(seed, 2)));
    }
  }
  summarise(report);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

std::string markdown_report(const GenerationEvalReport& report) {
  std::vector<std::pair<std::string, ScoreSummary>> rows;
  for (const GenerationEvalRow& row : report.rows) rows.emplace_back(row.name, row.summary);
  std::string out = markdown_table(rows);
  out += "\n| | Foot skating | Penetration | Floating | Jerk (m/s³) | Bone-length variation (m) |\n"
         "|---|---|---|---|---|---|\n";
  for (const GenerationEvalRow& row : report.rows) {
    const PlausibilitySummary& p = row.plausibility_summary;
    out += "| " + row.name + " |";
    for (const MeanInterval* m : {&p.skating, &p.penetration, &p.floating, &p.jerk, &p.bone_variation}) {
      char cell[64];
      std::snprintf(cell, sizeof cell, " %.3f ± %.3f |", m->mean, m->ci95);
      out += cell;
    }
    out += "\n";
  }
  if (report.multimodality_prompts > 0) {
    char line[200];
    std::snprintf(line, sizeof line, "\n| MultiModality (%d prompts x %d generations) | |\n|---|---|\n",
                  report.multimodality_prompts, kMultimodalityGenerations);
    out += line;
    for (const GenerationEvalRow& row : report.rows) {
      if (row.multimodality.empty()) continue;
      std::snprintf(line, sizeof line, "| %s | %.3f ± %.3f |\n", row.name.c_str(), row.multimodality_summary.mean,
                    row.multimodality_summary.ci95);
      out += line;
    }
  }
  char footer[160];
  std::snprintf(footer, sizeof footer, "\n%d clips, %d repetitions (mean ± 95 %% CI), R-precision batches of %d; %.1f s\n",
                report.clips, report.repeats, report.batch, report.seconds);
  return out + footer;
}

nlohmann::json json_report(const GenerationEvalReport& report) {
  nlohmann::json rows = nlohmann::json::array();
  for (const GenerationEvalRow& row : report.rows) {
    const ScoreSummary& s = row.summary;
    const PlausibilitySummary& p = row.plausibility_summary;
    nlohmann::json reps = nlohmann::json::array();
    for (size_t r = 0; r < row.scores.size(); ++r) {
      const GenerationScores& g = row.scores[r];
      const Plausibility& q = row.plausibility[r];
      reps.push_back({{"r_precision", g.matching.r_precision}, {"fid", g.fid}, {"mm_dist", g.matching.mm_dist},
                      {"diversity", g.diversity}, {"clip_score", g.clip_score}, {"skating", q.skating},
                      {"penetration", q.penetration}, {"floating", q.floating}, {"jerk", q.jerk},
                      {"bone_variation", q.bone_variation}});
    }
    nlohmann::json entry = {{"name", row.name},
                            {"r_precision_top1", interval_json(s.r_precision[0])},
                            {"r_precision_top2", interval_json(s.r_precision[1])},
                            {"r_precision_top3", interval_json(s.r_precision[2])},
                            {"fid", interval_json(s.fid)},
                            {"mm_dist", interval_json(s.mm_dist)},
                            {"diversity", interval_json(s.diversity)},
                            {"clip_score", interval_json(s.clip_score)},
                            {"skating", interval_json(p.skating)},
                            {"penetration", interval_json(p.penetration)},
                            {"floating", interval_json(p.floating)},
                            {"jerk", interval_json(p.jerk)},
                            {"bone_variation", interval_json(p.bone_variation)},
                            {"repetitions", reps}};
    if (!row.multimodality.empty())
      entry["multimodality"] = {{"summary", interval_json(row.multimodality_summary)}, {"repetitions", row.multimodality}};
    rows.push_back(std::move(entry));
  }
  nlohmann::json j = {{"clips", report.clips}, {"repeats", report.repeats}, {"batch", report.batch},
                       {"seconds", report.seconds}, {"rows", rows}};
  if (report.multimodality_prompts > 0)
    j["multimodality"] = {{"prompts", report.multimodality_prompts}, {"generations", kMultimodalityGenerations}};
  return j;
}

}  // namespace coamd::eval
