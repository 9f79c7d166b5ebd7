// What `coamd generate` and `coamd edit` do around the loop: load the three checkpoints, turn
// seconds / frames into token lengths, and write the motions (.npy, GIF, BVH, JSON) after every
// file's bytes are made, so a bad input or option writes nothing.
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "data/motion.h"
#include "generate/generate.h"
#include "train/ae_checkpoint.h"
#include "train/gen_checkpoint.h"
#include "train/mar_checkpoint.h"

namespace coamd::generate {

inline constexpr int kMaxFrames = 196;  // the training clips' longest (49 tokens)

struct LoadedModels {
  train::AeCheckpoint ae_checkpoint;
  train::MarCheckpoint mar_checkpoint;
  train::GenCheckpoint generator_checkpoint;
  std::unique_ptr<models::Autoencoder> ae;
  std::unique_ptr<models::Recognizer> mar;
  std::unique_ptr<models::Generator> generator;
  Models models() const;
};
// Reads all three files before building any network; each error names its file.
LoadedModels load_models(Context& ctx, const std::string& ae, const std::string& recognizer,
                         const std::string& generator);

// Token length of a request of `frames` frames (from --frames, or seconds times the frame rate),
// rounded down to whole tokens of 4 frames; Status::invalid_argument outside [4, kMaxFrames].
int tokens_for(double frames);

struct OutputPaths {
  std::string npy, gif, bvh, json;
};
// The paths of sample `index` of `count`: with several, "walk.npy" becomes "walk_2.npy" (1-based).
OutputPaths output_paths(const OutputPaths& paths, int index, int count);

// Makes every file's bytes for every motion (render, BVH, JSON), then writes them atomically.
// Returns the paths written.
std::vector<std::string> write_motions(const OutputPaths& paths, const std::vector<data::Motion>& motions,
                                       const std::vector<std::string>& captions,
                                       const nlohmann::json& settings);

}  // namespace coamd::generate
