// Evaluator checkpoints (train/checkpoint.h's layout, format "coamd-evaluator-1"): besides the
// shared parts (config, the motion statistics the evaluator normalises with), its word vectors
// (text/caption_features.h: metadata "word_vectors" and, with GloVe, the table as a tensor).
#pragma once

#include <memory>
#include <string>

#include "data/normalization.h"
#include "io/safetensors.h"
#include "models/evaluator.h"
#include "runtime/context.h"
#include "text/caption_features.h"

namespace coamd::train {

inline constexpr const char* kEvaluatorFormat = "coamd-evaluator-1";

struct EvaluatorCheckpoint {
  models::EvaluatorConfig config;
  data::NormStats stats;
  text::WordVectors words;
  // The frames every training batch was padded to (train.options' max_frames). The movement
  // encoder's convolutions see the padding past a clip's end, so the embeddings of one clip
  // depend on it: evaluation pads to the same length (as T2M pads every motion to 196).
  int max_frames = 196;
  io::Safetensors file;
};

void describe_evaluator(io::Safetensors& file, const models::Evaluator& evaluator, const data::NormStats& stats,
                        const text::WordVectors& words);
// describe_evaluator plus the parameters and train.options' max_frames, written atomically: a
// model saved outside the training loop (tests).
void save_evaluator(Context& ctx, const std::string& path, const models::Evaluator& evaluator,
                    const data::NormStats& stats, const text::WordVectors& words, int max_frames = 196);

// Status::format_error naming the file when it is not an evaluator checkpoint or its parts disagree.
EvaluatorCheckpoint read_evaluator_checkpoint(const std::string& path);
// The model with its parameters (the EMA ones when `ema` and present).
std::unique_ptr<models::Evaluator> load_evaluator(Context& ctx, const EvaluatorCheckpoint& checkpoint, bool ema = true);

}  // namespace coamd::train
