#include "data/bandai.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "data/canonicalize.h"
#include "data/files.h"
#include "data/npy.h"
#include "io/atomic_file.h"
#include "runtime/error.h"
#include "runtime/splitmix.h"

namespace coamd::data {
namespace {

int find_label(const std::vector<std::string>& labels, const std::string& name) {
  const auto it = std::find(labels.begin(), labels.end(), name);
  return it == labels.end() ? -1 : static_cast<int>(it - labels.begin());
}

// FNV-1a: a fixed, platform-independent order within each group.
int64_t parse_int(const std::string& field, const std::string& where, const char* column) {
  char* end = nullptr;
  const long long value = std::strtoll(field.c_str(), &end, 10);
  if (field.empty() || end != field.c_str() + field.size() || value < 0)
    fail(Status::format_error, where + column + " '" + field + "' is not a non-negative integer");
  return value;
}

std::string replace_all(std::string text, const std::string& from, const std::string& to) {
  for (size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size()))
    text.replace(at, from.size(), to);
  return text;
}

}  // namespace

const std::vector<std::string>& bandai_contents() {
  static const std::vector<std::string> contents = {
      "walk", "walk-turn-left", "walk-turn-right", "run", "wave-both-hands", "wave-left-hand",
      "wave-right-hand", "raise-up-both-hands", "raise-up-left-hand", "raise-up-right-hand"};
  return contents;
}

const std::vector<std::string>& bandai_styles() {
  static const std::vector<std::string> styles = {"active",   "elderly",   "exhausted", "feminine",
                                                  "masculine", "normal", "youthful"};
  return styles;
}

std::vector<BandaiClip> read_bandai_index(const std::string& path) {
  const auto lines = split_lines(io::read_file(path));
  if (lines.empty()) fail(Status::format_error, path + ": empty index");
  const auto header = split(lines[0], '\t');
  auto column = [&](const std::string& name) {
    const int c = find_label(header, name);
    if (c < 0) fail(Status::format_error, path + ":1: the header lacks the column '" + name + "'");
    return c;
  };
  const int c_id = column("clip_id"), c_start = column("start_frame"), c_frames = column("num_frames"),
            c_content = column("content"), c_style = column("style"), c_take = column("take");
  std::vector<BandaiClip> clips;
  for (size_t i = 1; i < lines.size(); ++i) {
    if (trim(lines[i]).empty()) continue;
    const std::string where = path + ":" + std::to_string(i + 1) + ": ";
    const auto f = split(lines[i], '\t');
    if (f.size() != header.size())
      fail(Status::format_error, where + "expected " + std::to_string(header.size()) + " tab-separated fields, found " +
                                     std::to_string(f.size()));
    BandaiClip clip;
    clip.id = f[c_id];
    clip.start = parse_int(f[c_start], where, "start_frame");
    clip.frames = static_cast<int>(parse_int(f[c_frames], where, "num_frames"));
    if (clip.frames < 1) fail(Status::format_error, where + "num_frames must be positive");
    clip.content = find_label(bandai_contents(), f[c_content]);
    clip.style = find_label(bandai_styles(), f[c_style]);
    if (clip.content < 0) fail(Status::format_error, where + "unknown content '" + f[c_content] + "'");
    if (clip.style < 0) fail(Status::format_error, where + "unknown style '" + f[c_style] + "'");
    clip.take = f[c_take];
    clips.push_back(std::move(clip));
  }
  return clips;
}

std::vector<int> bandai_split(const std::vector<BandaiClip>& clips, const std::string& split,
                              const std::vector<std::string>& held_out_styles) {
  require(split == "train" || split == "val" || split == "test" || split == "all",
          "bandai_split: unknown split '" + split + "' (train, val, test or all)");
  std::vector<bool> held(bandai_styles().size(), false);
  for (const auto& style : held_out_styles) {
    const int s = find_label(bandai_styles(), style);
    require(s >= 0, "bandai_split: unknown style '" + style + "'");
    held[s] = true;
  }
  std::vector<int> rows;
  if (split == "all") {
    for (size_t i = 0; i < clips.size(); ++i) rows.push_back(static_cast<int>(i));
    return rows;
  }
  if (split == "test" && !held_out_styles.empty()) {
    for (size_t i = 0; i < clips.size(); ++i)
      if (held[clips[i].style]) rows.push_back(static_cast<int>(i));
    return rows;
  }
  std::map<std::pair<int, int>, std::vector<int>> groups;
  for (size_t i = 0; i < clips.size(); ++i)
    if (!held[clips[i].style]) groups[{clips[i].content, clips[i].style}].push_back(static_cast<int>(i));
  for (auto& group : groups) {
    auto& members = group.second;
    std::sort(members.begin(), members.end(), [&](int a, int b) {
      const uint64_t ha = fnv1a(clips[a].id), hb = fnv1a(clips[b].id);
      return ha != hb ? ha < hb : clips[a].id < clips[b].id;
    });
    const int n = static_cast<int>(members.size());
    const int n_eval = n >= 3 ? std::max(1, static_cast<int>(std::lround(0.1 * n))) : 0;
    const int train_end = n - 2 * n_eval, val_end = n - n_eval;
    const int first = split == "train" ? 0 : split == "val" ? train_end : val_end;
    const int last = split == "train" ? train_end : split == "val" ? val_end : n;
    rows.insert(rows.end(), members.begin() + first, members.begin() + last);
  }
  std::sort(rows.begin(), rows.end());
  return rows;
}

std::vector<Caption> bandai_captions(int content, int style) {
  require(content >= 0 && content < static_cast<int>(bandai_contents().size()) && style >= 0 &&
              style < static_cast<int>(bandai_styles().size()),
          "bandai_captions: unknown content or style id");
  // Phrasings per action; "{side}" is filled from the content's left/right.
  static const std::map<std::string, std::vector<std::string>> actions = {
      {"walk", {"walks forward", "is walking straight ahead", "takes a walk"}},
      {"walk-turn-{side}", {"walks forward and turns {side}", "walks and makes a {side} turn", "walks, then turns to the {side}"}},
      {"run", {"runs forward", "is running straight ahead", "runs"}},
      {"wave-both-hands", {"waves both hands", "waves with both hands", "is waving both arms"}},
      {"wave-{side}-hand", {"waves the {side} hand", "waves with the {side} hand", "is waving the {side} arm"}},
      {"raise-up-both-hands", {"raises both hands up", "lifts both arms above the head", "puts both hands up"}},
      {"raise-up-{side}-hand", {"raises the {side} hand up", "lifts the {side} arm above the head", "puts the {side} hand up"}}};
  // Style: an adjective for the subject and a manner phrase; "normal" adds neither.
  static const std::vector<std::pair<std::string, std::string>> manners = {
      {"an energetic person", "in an active, energetic way"}, {"an elderly person", "like an elderly person"},
      {"an exhausted person", "in an exhausted way"},         {"a person", "in a feminine way"},
      {"a person", "in a masculine way"},                     {"a person", ""},
      {"a youthful person", "in a youthful way"}};
  const std::string& name = bandai_contents()[content];
  const std::string side = name.find("left") != std::string::npos ? "left"
                           : name.find("right") != std::string::npos ? "right" : "";
  const std::string key = side.empty() ? name : replace_all(name, side, "{side}");
  const auto& manner = manners[style];
  std::vector<Caption> captions;
  for (const auto& phrase : actions.at(key)) {
    const std::string verb = replace_all(phrase, "{side}", side);
    captions.push_back({manner.first + " " + verb + ".", {}});
    captions.push_back({"someone " + verb + (manner.second.empty() ? "" : " " + manner.second) + ".", {}});
  }
  return captions;
}

BandaiDataset load_bandai(const std::string& dir, const BandaiOptions& options) {
  const auto index = read_bandai_index(dir + "/index.tsv");
  NpyFile joints(dir + "/joints.npy");
  const auto& shape = joints.header().shape;
  if (shape.size() != 3 || shape[1] != 22 || shape[2] != 3)
    fail(Status::format_error, dir + "/joints.npy: expected shape (N, 22, 3)");
  BandaiDataset out;
  out.data.skeleton = &smpl22();
  const auto rows = bandai_split(index, options.split, options.held_out_styles);
  out.data.report.ids = static_cast<int>(rows.size());
  for (const int row : rows) {
    const BandaiClip& clip = index[row];
    if (clip.start + clip.frames > joints.rows())
      fail(Status::format_error, dir + "/index.tsv:" + std::to_string(row + 2) + ": clip '" + clip.id +
                                     "' ends after the last frame of joints.npy");
    auto array = joints.read_rows<float>(clip.start, clip.frames);
    Motion motion{clip.frames, 22, std::move(array.data)};
    if (options.canonicalize) canonicalize(motion, smpl22());
    const int c = static_cast<int>(out.data.clips.size());
    out.data.entries.push_back({clip.id, c, 0, clip.frames, bandai_captions(clip.content, clip.style)});
    out.data.clip_ids.push_back(clip.id);
    out.data.clips.push_back(std::move(motion));
    out.labels.push_back(clip);
  }
  return out;
}

}  // namespace coamd::data
