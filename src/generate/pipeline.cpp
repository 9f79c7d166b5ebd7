#include "generate/pipeline.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <utility>

#include "data/bvh.h"
#include "data/npy.h"
#include "data/skeleton.h"
#include "eval/recognition.h"
#include "io/atomic_file.h"
#include "io/motion_json.h"
#include "render/stick_figure.h"
#include "runtime/error.h"

namespace coamd::generate {

int tokens_for(double frames) {
  char got[32];
  std::snprintf(got, sizeof got, "%g", frames);
  require(std::isfinite(frames) && frames >= 4 && frames <= kMaxFrames,
          "generate: the length must be 4 to " + std::to_string(kMaxFrames) + " frames, got " + got);
  return static_cast<int>(std::floor(frames + 1e-9)) / 4;
}

std::vector<int> predicted_tokens(Context& ctx, const LoadedModels& m, const std::vector<std::string>& texts,
                                  uint64_t seed) {
  require(m.length_predictor != nullptr, "'" + m.generator_checkpoint.file.source() +
                                             "' has no length predictor: give --seconds or --frames");
  std::vector<int> tokens = m.length_predictor->sample(eval::embed_texts(ctx, *m.mar, texts).values, seed);
  for (int& t : tokens) t = std::clamp(t, 1, m.generator_checkpoint.max_tokens);
  return tokens;
}

std::vector<Request> text_requests(Context& ctx, const LoadedModels& m, const std::vector<std::string>& texts,
                                   const std::vector<int>& frames, uint64_t seed) {
  require(!texts.empty(), "generate: give a prompt");
  require(frames.size() == texts.size(), "generate: " + std::to_string(frames.size()) + " lengths for " +
                                             std::to_string(texts.size()) + " prompts");
  std::vector<Request> requests;
  std::vector<std::string> predicted;  // the prompts whose length the predictor draws
  for (size_t i = 0; i < texts.size(); ++i) {
    require(texts[i].find_first_not_of(" \t\r\n") != std::string::npos,
            "generate: prompt " + std::to_string(i + 1) + " is empty");
    const bool predict = frames[i] == 0;
    const int tokens = tokens_for(predict ? kDefaultSeconds * data::smpl22().fps : frames[i]);
    requests.push_back({texts[i], tokens, {}, {}});
    if (predict && m.length_predictor) predicted.push_back(texts[i]);
  }
  if (!predicted.empty()) {
    const auto tokens = predicted_tokens(ctx, m, predicted, seed);
    size_t next = 0;
    for (size_t i = 0; i < texts.size(); ++i)
      if (frames[i] == 0) requests[i].tokens = tokens[next++];
  }
  return requests;
}

OutputPaths output_paths(const OutputPaths& p, int index, int count) {
  if (count == 1) return p;
  auto numbered = [&](const std::string& path) {
    if (path.empty()) return path;
    const std::filesystem::path fs(path);
    return (fs.parent_path() / (fs.stem().string() + "_" + std::to_string(index + 1) + fs.extension().string())).string();
  };
  return {numbered(p.npy), numbered(p.gif), numbered(p.bvh), numbered(p.json)};
}

std::vector<std::string> write_motions(const OutputPaths& paths, const std::vector<data::Motion>& motions,
                                       const std::vector<std::string>& captions, const nlohmann::json& settings) {
  const data::Skeleton& skeleton = data::smpl22();
  std::vector<std::pair<std::string, std::string>> files;  // path, bytes
  for (size_t i = 0; i < motions.size(); ++i) {
    const OutputPaths p = output_paths(paths, static_cast<int>(i), static_cast<int>(motions.size()));
    const data::Motion& m = motions[i];
    data::check_motion(m, skeleton, "generated motion " + std::to_string(i + 1));
    if (!p.gif.empty()) {
      render::RenderOptions options;
      options.caption = captions[i];
      options.fps = skeleton.fps;
      files.emplace_back(p.gif, render::render_gif(m, skeleton, options));
    }
    if (!p.bvh.empty()) {
      data::BvhExportOptions options;
      options.fps = skeleton.fps;
      files.emplace_back(p.bvh, data::format_bvh(data::motion_to_bvh(m, skeleton, options)));
    }
    if (!p.json.empty()) {
      nlohmann::json s = settings;
      s["text"] = captions[i];
      files.emplace_back(p.json, io::motion_json(m, skeleton, s).dump() + "\n");
    }
  }
  std::vector<std::string> written;
  for (size_t i = 0; i < motions.size(); ++i) {
    const std::string npy = output_paths(paths, static_cast<int>(i), static_cast<int>(motions.size())).npy;
    if (npy.empty()) continue;
    data::write_npy(npy, motions[i].xyz.data(), {motions[i].frames, motions[i].joints, 3});
    written.push_back(npy);
  }
  for (const auto& [path, bytes] : files) {
    io::write_file_atomic(path, bytes);
    written.push_back(path);
  }
  return written;
}

}  // namespace coamd::generate
