// A loaded motion dataset: the clips (joint positions) and the entries that training samples from.
// An entry is a frame range of one clip with its captions; HumanML3D's timed captions make
// sub-clip entries, so several entries can share one clip.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "data/motion.h"
#include "data/skeleton.h"

namespace coamd::data {

struct Caption {
  std::string text;                 // the raw caption
  std::vector<std::string> tokens;  // "word/POS" tokens (may be empty)
};

struct Entry {
  std::string name;  // the clip id, or "<clip id>@<text line>" for a timed sub-clip
  int clip = 0;      // index into Dataset::clips
  int start = 0;     // first frame in the clip
  int frames = 0;
  std::vector<Caption> captions;
};

// What a loader left out, so a run can show it: every item names the file (and line) and why.
struct LoadReport {
  int ids = 0;                // ids listed by the split
  int filtered_by_length = 0; // clips or sub-clips outside [min_frames, max_frames)
  std::vector<std::string> skipped;  // malformed or missing data, one reason each
};

// "<n> ids, <k> filtered by length, <m> skipped" and the first max_reasons reasons, one a line.
std::string describe(const LoadReport& report, int max_reasons = 10);

// What a loader does with data it cannot read (a clip whose file is corrupt, a malformed caption
// line): skip it and warn (the default), or, strict, fail. Commands reach the loaders through
// other modules (train::load_motion_split), so the policy is the process's: the CLI sets it
// once, from --strict, before any command runs.
struct BadDataPolicy {
  bool strict = false;
  std::ostream* warnings = nullptr;  // where skipped items are reported; nullptr: not reported
};
void set_bad_data_policy(const BadDataPolicy& policy);

// Applies the policy to a finished load of `what` (e.g. "split 'train' of 'data/x'"): nothing
// when nothing was skipped; strict, Status::format_error listing the first reasons; otherwise
// a warning with the count and the reasons.
void report_bad_data(const LoadReport& report, const std::string& what);

struct Dataset {
  const Skeleton* skeleton = nullptr;
  std::vector<std::string> clip_ids;  // aligned with clips
  std::vector<Motion> clips;
  std::vector<Entry> entries;
  LoadReport report;
};

}  // namespace coamd::data
