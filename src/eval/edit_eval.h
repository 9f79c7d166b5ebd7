// `coamd eval edit` (issue 12; paper table 6; model-spec section 7): the four temporal editing
// tasks on a split's real motions, scored as `eval generation` scores generation.
//
// Repetition r draws one caption per entry as eval generation does (the same seeds, so the Real
// row is the same); for each task, every real motion (eval::EvalSet's: at most 196 frames, whole
// tokens) is edited with its caption, its tokens regenerated as generate::edit_tokens marks them
// (inpaint: the middle half, outpaint: a quarter at each end, prefix: the second half given the
// first, suffix: the first half given the second), the kept frames left as they are. The edited
// motions get the table-1 scores against the real ones, the physical plausibility measures, and
// the seam figure: eval::seam_jump (position step and velocity change across the boundary) at
// every boundary between kept and regenerated frames, averaged over the boundaries, beside the
// same measure of the real motion at the same frames (what a seamless edit would show).
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "eval/generation_eval.h"
#include "eval/kinematics.h"
#include "generate/edit.h"

namespace coamd::eval {

struct EditEvalOptions : EvalSetOptions {
  std::vector<std::string> tasks = {"inpaint", "outpaint", "prefix", "suffix"};  // generate::edit_mode_by_name
};

struct SeamRow {
  std::string name;
  int seams = 0;                        // boundaries per repetition
  std::vector<SeamJump> edited;         // per repetition, the mean over the boundaries
  SeamJump real;                        // the real motions at the same frames
  MeanInterval position, velocity;      // of `edited` over the repetitions
};

struct EditEvalReport {
  GenerationEvalReport table;  // "Real", then one row per task
  std::vector<SeamRow> seams;  // one per task
};

// The paper's name of a task ("inpaint" -> "Temporal inpainting", "prefix" -> "Prefix", ...).
std::string edit_task_title(const std::string& task);

EditEvalReport evaluate_editing(Context& ctx, const EditEvalOptions& options);

// markdown_report of the table, then the seam table.
std::string markdown_report(const EditEvalReport& report);
// json_report of the table with "seams": per task the mean and 95 % interval of each jump, the
// real motions' and the per-repetition values.
nlohmann::json json_report(const EditEvalReport& report);

}  // namespace coamd::eval
