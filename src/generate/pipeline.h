// What `coamd generate` and `coamd edit` do around the loop (generate/bundle.h loads the models): turn
// seconds / frames into token lengths, and write the motions (.npy, GIF, BVH, JSON) after every
// file's bytes are made, so a bad input or option writes nothing.
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "data/motion.h"
#include "generate/bundle.h"
#include "generate/generate.h"

namespace coamd::generate {

inline constexpr int kMaxFrames = 196;  // the training clips' longest (49 tokens)

// Token length of a request of `frames` frames (from --frames, or seconds times the frame rate),
// rounded down to whole tokens of 4 frames; Status::invalid_argument outside [4, kMaxFrames].
int tokens_for(double frames);

// The token lengths the bundle's length predictor draws for `texts` (one each, by inverse CDF on
// Philox stream `seed`, so a seed fixes them), at least 1; Status::invalid_argument when the
// generator was trained without one.
std::vector<int> predicted_tokens(Context& ctx, const LoadedModels& models, const std::vector<std::string>& texts,
                                  uint64_t seed);

// The requests of `texts` with lengths `frames` (one each; 0: drawn by the length predictor on
// `seed`, or kDefaultSeconds when the generator has none). Status::invalid_argument for an empty
// prompt, a count mismatch or a length outside tokens_for's range.
inline constexpr double kDefaultSeconds = 6;
std::vector<Request> text_requests(Context& ctx, const LoadedModels& models, const std::vector<std::string>& texts,
                                   const std::vector<int>& frames, uint64_t seed);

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
