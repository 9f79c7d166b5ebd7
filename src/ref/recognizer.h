// The recognizer (models/recognizer.h) in double precision on the host: both towers, the
// description and recognition losses with every parameter gradient, and the guidance score with
// its input gradient, using the device's dropout streams. Slow loops: for small configurations.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "models/recognizer.h"
#include "ref/encoder_layer.h"
#include "ref/ref.h"

namespace coamd::ref {

// params: every parameter of models::Recognizer by name, the word table ("text.words") included
// whether frozen or not. motion: flat [N, T, 66].
struct MarRefBatch {
  Vec motion;
  std::vector<int> lengths;
  int frames = 0;
  std::vector<std::vector<int32_t>> captions;
  std::vector<std::vector<int32_t>> class_texts;  // token ids per class
  std::vector<int> target_class;
  std::vector<std::vector<int>> classes;
};

struct MarRefResult {
  double total = 0, recognition = 0;
  std::array<double, models::kMarEmbeddings> description{};
  std::array<Mat, models::kMarEmbeddings> e;  // [N, E] each
  Mat t;                                      // caption (then class-text) embeddings
  NamedParams grads;                          // d total / d parameter (frozen words excluded)
};
MarRefResult recognizer_loss(const models::MarConfig& config, const NamedParams& params,
                             const MarRefBatch& batch, bool train, uint64_t seed,
                             bool with_grads);

// Text embeddings [N, E] of token-id lists (inference: dropout off).
Mat recognizer_text(const models::MarConfig& config, const NamedParams& params,
                    const std::vector<std::vector<int32_t>>& token_ids);

// S_b = sum_k w_k cos(e_k(x_b), c_b) and dS/dx (flat [B, T, 66]); dropout off.
struct MarRefGuidance {
  Vec score, d_x;
};
MarRefGuidance recognizer_guidance(const models::MarConfig& config, const NamedParams& params,
                                   const Vec& x, const std::vector<int>& lengths, int frames,
                                   const Mat& c, const models::GuidanceWeights& weights,
                                   bool with_grad = true);

}  // namespace coamd::ref
