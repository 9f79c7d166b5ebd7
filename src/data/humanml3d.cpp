#include "data/humanml3d.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "data/files.h"
#include "data/npy.h"
#include "io/atomic_file.h"
#include "runtime/error.h"

namespace coamd::data {
namespace {

// Frames per second of the timestamps in texts files, for HumanML3D and KIT-ML alike.
constexpr double kCaptionFps = 20.0;

bool parse_seconds(const std::string& field, double& value) {
  const std::string text = trim(field);
  if (text.empty()) return false;
  char* end = nullptr;
  value = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size()) return false;
  if (std::isnan(value)) value = 0.0;
  return std::isfinite(value) && value >= 0.0;
}

// Loads new_joints/<id>.npy as a Motion of the skeleton; "" on success, else the reason.
std::string load_clip(const std::string& path, const Skeleton& skeleton, Motion& motion) {
  try {
    auto array = read_npy<float>(path);
    if (array.shape.size() != 3 || array.shape[1] != skeleton.num_joints() || array.shape[2] != 3)
      return path + ": expected shape (T, " + std::to_string(skeleton.num_joints()) + ", 3)";
    for (const float v : array.data)
      if (!std::isfinite(v)) return path + ": non-finite joint position";
    motion.frames = static_cast<int>(array.shape[0]);
    motion.joints = skeleton.num_joints();
    motion.xyz = std::move(array.data);
    return {};
  } catch (const Error& e) {
    return e.what();
  }
}

}  // namespace

std::vector<std::string> read_split(const std::string& dir, const std::string& split) {
  std::vector<std::string> ids;
  for (const auto& line : split_lines(io::read_file(dir + "/" + split + ".txt"))) {
    const std::string id = trim(line);
    if (!id.empty()) ids.push_back(id);
  }
  return ids;
}

std::vector<TimedCaption> parse_captions(const std::string& text, const std::string& file,
                                         std::vector<std::string>& skipped) {
  std::vector<TimedCaption> captions;
  const auto lines = split_lines(text);
  for (size_t i = 0; i < lines.size(); ++i) {
    if (trim(lines[i]).empty()) continue;
    const std::string where = file + ":" + std::to_string(i + 1) + ": ";
    const size_t bad_byte = invalid_utf8_at(lines[i]);
    if (bad_byte != std::string::npos) {
      skipped.push_back(where + "not UTF-8 text (byte " + std::to_string(bad_byte + 1) + " of the line)");
      continue;
    }
    const auto fields = split(trim(lines[i]), '#');
    if (fields.size() != 4) {
      skipped.push_back(where + "expected 4 '#'-separated fields, found " + std::to_string(fields.size()));
      continue;
    }
    TimedCaption c;
    c.line = static_cast<int>(i + 1);
    c.caption.text = trim(fields[0]);
    if (c.caption.text.empty()) {
      skipped.push_back(where + "empty caption");
      continue;
    }
    for (const auto& token : split(trim(fields[1]), ' '))
      if (!token.empty()) c.caption.tokens.push_back(token);
    if (!parse_seconds(fields[2], c.start) || !parse_seconds(fields[3], c.end)) {
      skipped.push_back(where + "start/end '" + fields[2] + "', '" + fields[3] +
                        "' are not non-negative numbers");
      continue;
    }
    captions.push_back(std::move(c));
  }
  return captions;
}

Dataset load_humanml3d(const std::string& dir, const HumanML3DOptions& options) {
  require(options.skeleton != nullptr, "load_humanml3d: no skeleton");
  const Skeleton& skeleton = *options.skeleton;
  const int min_frames = options.min_frames > 0 ? options.min_frames : skeleton.min_frames;
  const int max_frames = options.max_frames;
  require(min_frames < max_frames, "load_humanml3d: min_frames must be below max_frames");
  auto passes = [&](int frames) { return frames >= min_frames && frames < max_frames; };

  Dataset data;
  data.skeleton = &skeleton;
  auto ids = read_split(dir, options.split);
  if (options.limit > 0 && ids.size() > static_cast<size_t>(options.limit)) ids.resize(options.limit);
  data.report.ids = static_cast<int>(ids.size());
  for (const auto& id : ids) {
    Motion motion;
    const std::string reason = load_clip(dir + "/new_joints/" + id + ".npy", skeleton, motion);
    if (!reason.empty()) {
      data.report.skipped.push_back(reason);
      continue;
    }
    if (!passes(motion.frames)) {
      ++data.report.filtered_by_length;
      continue;
    }
    const std::string text_path = dir + "/texts/" + id + ".txt";
    std::string text;
    try {
      text = io::read_file(text_path);
    } catch (const Error& e) {
      data.report.skipped.push_back(e.what());
      continue;
    }
    const int clip = static_cast<int>(data.clips.size());
    Entry whole{id, clip, 0, motion.frames, {}};
    std::vector<Entry> parts;
    for (auto& c : parse_captions(text, text_path, data.report.skipped)) {
      if (c.start == 0.0 && c.end == 0.0) {
        whole.captions.push_back(std::move(c.caption));
        continue;
      }
      // Python slice semantics of the reference: both ends clamp to the clip.
      const int start = static_cast<int>(std::min<double>(c.start * kCaptionFps, motion.frames));
      const int end = static_cast<int>(std::min<double>(c.end * kCaptionFps, motion.frames));
      const int frames = std::max(0, end - start);
      if (!passes(frames)) {
        ++data.report.filtered_by_length;
        continue;
      }
      parts.push_back({id + "@" + std::to_string(c.line), clip, start, frames, {std::move(c.caption)}});
    }
    if (whole.captions.empty() && parts.empty()) continue;
    if (!whole.captions.empty()) data.entries.push_back(std::move(whole));
    for (auto& part : parts) data.entries.push_back(std::move(part));
    data.clip_ids.push_back(id);
    data.clips.push_back(std::move(motion));
  }
  report_bad_data(data.report, "split '" + options.split + "' of '" + dir + "'");
  return data;
}

void write_humanml3d_clip(const std::string& dir, const std::string& id, const Motion& motion,
                          const std::vector<Caption>& captions) {
  require(motion.xyz.size() == static_cast<size_t>(motion.frames) * motion.joints * 3,
          "write_humanml3d_clip: the motion's size does not match its frames and joints");
  make_dirs(dir + "/new_joints");
  write_npy(dir + "/new_joints/" + id + ".npy", motion.xyz.data(), {motion.frames, motion.joints, 3});
  if (captions.empty()) return;
  std::string text;
  for (const auto& c : captions) {
    require(c.text.find('#') == std::string::npos && c.text.find('\n') == std::string::npos,
            "write_humanml3d_clip: a caption may not contain '#' or a newline");
    text += c.text + "#";
    for (size_t i = 0; i < c.tokens.size(); ++i) text += (i ? " " : "") + c.tokens[i];
    text += "#0.0#0.0\n";
  }
  make_dirs(dir + "/texts");
  io::write_file_atomic(dir + "/texts/" + id + ".txt", text);
}

void add_to_split(const std::string& dir, const std::string& split, const std::string& id) {
  const std::string path = dir + "/" + split + ".txt";
  std::vector<std::string> ids;
  if (std::filesystem::exists(path)) ids = read_split(dir, split);
  if (std::find(ids.begin(), ids.end(), id) != ids.end()) return;
  ids.push_back(id);
  std::string text;
  for (const auto& i : ids) text += i + "\n";
  io::write_file_atomic(path, text);
}

}  // namespace coamd::data
