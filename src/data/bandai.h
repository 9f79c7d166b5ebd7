// Bandai-Namco-Research-Motiondataset-2 in the shared layout (shared/README.md): joints.npy
// (N, 22, 3), floored, not canonicalised, and index.tsv with one row per clip (clip_id,
// start_frame, num_frames, content, source, src_fps, src_frames, style, take, tpose_dropped).
// The dataset has action and style labels only; the captions made here are TEMPLATED from the
// labels (a few phrasings per action and style), not human-written.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "data/dataset.h"

namespace coamd::data {

// The label vocabularies, in a fixed order (label id = index).
const std::vector<std::string>& bandai_contents();  // walk, walk-turn-left, ..., raise-up-right-hand
const std::vector<std::string>& bandai_styles();    // active, elderly, ..., youthful

struct BandaiClip {
  std::string id;
  int64_t start = 0;
  int frames = 0;
  int content = 0;  // index into bandai_contents()
  int style = 0;    // index into bandai_styles()
  std::string take;
};

// Parses index.tsv; Status::format_error naming the file and line for a malformed row or an
// unknown label.
std::vector<BandaiClip> read_bandai_index(const std::string& path);

// Rows of the index in a split. "train" / "val" / "test": a fixed stratified split, 80/10/10
// within every content x style group (clips ordered by a hash of their id, so the split does not
// depend on file order or on the platform; a group of n >= 3 clips gives val and test at least
// one each). "all": every row. With held-out styles (leave-styles-out), train and val keep only
// the other styles and test is every clip of the held-out styles.
std::vector<int> bandai_split(const std::vector<BandaiClip>& clips, const std::string& split,
                              const std::vector<std::string>& held_out_styles = {});

// Templated captions for a content x style pair (Status::invalid_argument for unknown ids).
std::vector<Caption> bandai_captions(int content, int style);

struct BandaiOptions {
  std::string split = "train";
  std::vector<std::string> held_out_styles;
  bool canonicalize = true;  // HumanML3D canonical frame, as the models expect
};

struct BandaiDataset {
  Dataset data;                   // one whole-clip entry per clip, captions templated
  std::vector<BandaiClip> labels; // aligned with data.clips
};

BandaiDataset load_bandai(const std::string& dir, const BandaiOptions& options = {});

}  // namespace coamd::data
