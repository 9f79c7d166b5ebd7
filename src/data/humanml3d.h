// HumanML3D / KIT-ML loader (model-spec §1.1-1.2). Layout under the dataset directory:
//   new_joints/<id>.npy   float32 (T, J, 3) joint positions (J = 22 HumanML3D, 21 KIT-ML)
//   texts/<id>.txt        one caption per line: "<caption>#<word/POS ...>#<start_s>#<end_s>"
//   <split>.txt           one id per line (train, val, test, ...)
// As in the reference loaders: a clip with T outside [min_frames, max_frames) is dropped with all
// its captions; a caption with start = end = 0 (or NaN) describes the whole clip; any other
// caption describes frames [int(start * 20), int(end * 20)) (the factor is 20 for KIT-ML too),
// which becomes its own entry "<id>@<line>" if its length passes the same filter. A clip becomes
// a whole-clip entry only when at least one caption describes the whole clip.
// Malformed or missing files and lines are skipped and listed in Dataset::report, then reported
// by the bad-data policy (dataset.h: a warning, or an error when strict).
#pragma once

#include <string>
#include <vector>

#include "data/dataset.h"

namespace coamd::data {

struct HumanML3DOptions {
  const Skeleton* skeleton = &smpl22();  // &kit21() for KIT-ML
  std::string split = "train";           // reads <dir>/<split>.txt
  int min_frames = 0;                    // 0: the skeleton's (40 HumanML3D, 24 KIT-ML)
  int max_frames = 200;                  // exclusive
  int limit = 0;                         // > 0: only the first `limit` ids of the split
};

Dataset load_humanml3d(const std::string& dir, const HumanML3DOptions& options = {});

// The ids of <dir>/<split>.txt (io_error when it is missing).
std::vector<std::string> read_split(const std::string& dir, const std::string& split);

// One parsed line of a texts file; start/end in seconds (NaN read as 0).
struct TimedCaption {
  Caption caption;
  double start = 0.0, end = 0.0;
  int line = 0;  // 1-based
};

// Parses a texts file's content; malformed lines (not 4 fields, no caption, bad times, not UTF-8)
// go to `skipped` as "<file>:<line>: <reason>".
std::vector<TimedCaption> parse_captions(const std::string& text, const std::string& file,
                                         std::vector<std::string>& skipped);

// Writes a clip (and its captions, whole-clip) in the layout above: new_joints/<id>.npy and, when
// captions are given, texts/<id>.txt. Creates the directories.
void write_humanml3d_clip(const std::string& dir, const std::string& id, const Motion& motion,
                          const std::vector<Caption>& captions);

// Adds id to <dir>/<split>.txt (created when missing) unless it is listed already.
void add_to_split(const std::string& dir, const std::string& split, const std::string& id);

}  // namespace coamd::data
