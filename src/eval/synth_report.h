// `coamd synth-report`: kinematic fidelity of a procedural dataset (`coamd synth`) beside motion
// capture (Bandai-2, shared/data/bandai2), per action present in both, as one table.
// Procedural clips count for an action only when it is their only label (no cross-fades in the
// statistics); the Bandai-2 contents map to the synth labels as
//   walk -> walk forward, run -> run, walk-turn-left/right -> turn left/right,
//   wave-<side>-hand(s) -> wave <side> hand(s), raise-up-<side>-hand(s) -> raise <side> hand(s).
#pragma once

#include <string>

namespace coamd::eval {

struct SynthReportOptions {
  std::string data_dir;  // a `coamd synth` directory (new_joints/, all.txt, labels.json)
  std::string real_dir;  // a Bandai-2 directory (joints.npy, index.tsv); empty: procedural only
  double fps = 20.0;
};

// The report as a Markdown table (one row per action and statistic).
std::string synth_report(const SynthReportOptions& options);

}  // namespace coamd::eval
