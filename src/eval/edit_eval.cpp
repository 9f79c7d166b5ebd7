#include "eval/edit_eval.h"

#include <chrono>
#include <cstdio>
#include <ostream>

#include "ops/philox.h"
#include "runtime/error.h"

namespace coamd::eval {
namespace {

constexpr int kEditBatch = 32;

// The mean seam jumps of motions at the boundaries of their edit masks.
SeamJump mean_seam(const std::vector<const data::Motion*>& motions, const std::vector<std::vector<uint8_t>>& masks,
                   double fps, int* count) {
  SeamJump sum;
  int n = 0;
  for (size_t i = 0; i < motions.size(); ++i)
    for (size_t l = 1; l < masks[i].size(); ++l) {
      if (masks[i][l] == masks[i][l - 1]) continue;
      const SeamJump j = seam_jump(*motions[i], int(4 * l), fps);
      sum.position += j.position;
      sum.velocity += j.velocity;
      ++n;
    }
  if (count) *count = n;
  if (n > 0) sum.position /= n, sum.velocity /= n;
  return sum;
}

nlohmann::json jump_json(const SeamJump& j) { return {{"position", j.position}, {"velocity", j.velocity}}; }

}  // namespace

std::string edit_task_title(const std::string& task) {
  switch (generate::edit_mode_by_name(task)) {
    case generate::EditMode::inpaint: return "Temporal inpainting";
    case generate::EditMode::outpaint: return "Temporal outpainting";
    case generate::EditMode::prefix: return "Prefix";
    case generate::EditMode::suffix: return "Suffix";
  }
  return task;
}

EditEvalReport evaluate_editing(Context& ctx, const EditEvalOptions& o) {
  const std::string name = "eval edit";
  const auto start = std::chrono::steady_clock::now();
  require(!o.tasks.empty(), name + ": no editing task given");
  std::vector<generate::EditMode> modes;
  for (const std::string& task : o.tasks) modes.push_back(generate::edit_mode_by_name(task));
  EvalSet set(ctx, o, name);
  const int n = set.size();
  generate::LoadedModels models = generate::load_bundle(ctx, o.bundle);

  EditEvalReport report;
  GenerationEvalReport& table = report.table;
  table.clips = n;
  table.repeats = o.repeats;
  table.batch = o.batch;
  table.rows.push_back({"Real", {}, {}, {}, {}, {}, {}});
  // The masks of every task, and the real motions' seams at their boundaries.
  std::vector<std::vector<std::vector<uint8_t>>> masks(modes.size());
  std::vector<const data::Motion*> real_ptrs;
  for (const data::Motion& m : set.real()) real_ptrs.push_back(&m);
  for (size_t t = 0; t < modes.size(); ++t) {
    for (const data::Motion& m : set.real()) masks[t].push_back(generate::edit_tokens(modes[t], m.frames / 4));
    table.rows.push_back({edit_task_title(o.tasks[t]), {}, {}, {}, {}, {}, {}});
    SeamRow seams;
    seams.name = table.rows.back().name;
    seams.real = mean_seam(real_ptrs, masks[t], set.fps(), &seams.seams);
    report.seams.push_back(std::move(seams));
  }
  for (int r = 0; r < o.repeats; ++r) {
    if (o.progress) *o.progress << name << ": repetition " << r + 1 << "/" << o.repeats << std::endl;
    const uint64_t seed = ops::philox::derive_seed(o.seed, uint64_t(r));
    const std::vector<const data::Caption*> captions = set.draw_captions(seed);
    const Features text = set.embed_captions(captions);
    table.rows[0].scores.push_back(set.score(text, set.real_embedding(), seed));
    table.rows[0].plausibility.push_back(set.real_plausibility());
    for (size_t t = 0; t < modes.size(); ++t) {
      // Every task edits from the same seeds; batch b draws from a seed derived from r and b.
      std::vector<data::Motion> edited;
      for (int begin = 0; begin < n; begin += kEditBatch) {
        std::vector<generate::EditRequest> batch;
        for (int i = begin; i < std::min(n, begin + kEditBatch); ++i)
          batch.push_back({&set.real()[size_t(i)], captions[size_t(i)]->text, masks[t][size_t(i)]});
        generate::GenerateOptions g = o.generation;
        g.seed = ops::philox::derive_seed(seed, uint64_t(1 + begin / kEditBatch));
        for (generate::EditResult& e : generate::edit_motions(ctx, models.models(), batch, g))
          edited.push_back(std::move(e.motion));
      }
      std::vector<const data::Motion*> edited_ptrs;
      for (const data::Motion& m : edited) edited_ptrs.push_back(&m);
      GenerationEvalRow& row = table.rows[t + 1];
      row.scores.push_back(set.score(text, set.embed_motions(edited_ptrs), seed));
      row.plausibility.push_back(plausibility(edited_ptrs, set.fps()));
      report.seams[t].edited.push_back(mean_seam(edited_ptrs, masks[t], set.fps(), nullptr));
    }
  }
  summarise(table);
  for (SeamRow& s : report.seams) {
    std::vector<double> position, velocity;
    for (const SeamJump& j : s.edited) position.push_back(j.position), velocity.push_back(j.velocity);
    s.position = mean_ci95(position);
    s.velocity = mean_ci95(velocity);
  }
  table.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

std::string markdown_report(const EditEvalReport& report) {
  std::string out = markdown_report(report.table);
  out += "\n| Seams | boundaries | position step (mm) | real (mm) | velocity change (m/s) | real (m/s) |\n"
         "|---|---|---|---|---|---|\n";
  for (const SeamRow& s : report.seams) {
    char line[256];
    std::snprintf(line, sizeof line, "| %s | %d | %.1f ± %.1f | %.1f | %.3f ± %.3f | %.3f |\n", s.name.c_str(), s.seams,
                  1000 * s.position.mean, 1000 * s.position.ci95, 1000 * s.real.position, s.velocity.mean,
                  s.velocity.ci95, s.real.velocity);
    out += line;
  }
  return out;
}

nlohmann::json json_report(const EditEvalReport& report) {
  nlohmann::json j = json_report(report.table);
  nlohmann::json seams = nlohmann::json::array();
  for (const SeamRow& s : report.seams) {
    nlohmann::json reps = nlohmann::json::array();
    for (const SeamJump& e : s.edited) reps.push_back(jump_json(e));
    seams.push_back({{"name", s.name},
                     {"boundaries", s.seams},
                     {"position", {{"mean", s.position.mean}, {"ci95", s.position.ci95}}},
                     {"velocity", {{"mean", s.velocity.mean}, {"ci95", s.velocity.ci95}}},
                     {"real", jump_json(s.real)},
                     {"repetitions", reps}});
  }
  j["seams"] = seams;
  return j;
}

}  // namespace coamd::eval
