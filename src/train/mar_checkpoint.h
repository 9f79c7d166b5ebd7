// Recognizer checkpoints (train/checkpoint.h's layout, format "coamd-mar-1"): besides the shared
// parts, the vocabulary ("vocabulary", text::Vocabulary's JSON), the training classes' texts
// ("classes", a JSON list) and, with frozen word vectors, the frozen table as its own tensor.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "data/normalization.h"
#include "io/safetensors.h"
#include "models/recognizer.h"
#include "runtime/context.h"

namespace coamd::train {

inline constexpr const char* kMarFormat = "coamd-mar-1";

struct MarCheckpoint {
  models::MarConfig config;
  data::NormStats stats;
  text::Vocabulary vocabulary;
  std::vector<std::string> classes;  // the training classes' texts (may be empty)
  int max_frames = 196;              // the longest clip of training (train.options' max_frames)
  io::Safetensors file;
};

// Adds the recognizer's own parts (format, config, statistics, vocabulary, classes, frozen table).
void describe_recognizer(Context& ctx, io::Safetensors& file, models::Recognizer& mar,
                         const data::NormStats& stats, const std::vector<std::string>& classes);

// describe_recognizer plus the parameters and train.options' max_frames, written atomically: a
// model saved outside the training loop (tests, conversions).
void save_recognizer(Context& ctx, const std::string& path, models::Recognizer& mar,
                     const data::NormStats& stats, const std::vector<std::string>& classes,
                     int max_frames = 196);

// Status::format_error naming the file when it is not a recognizer checkpoint or its parts disagree.
MarCheckpoint read_mar_checkpoint(const std::string& path);
// The same from a file already parsed (`file.source()` names it in errors).
MarCheckpoint mar_checkpoint(io::Safetensors file);
// The model of a checkpoint with its parameters (the EMA ones when `ema` and present) and its
// training classes set as the class texts.
std::unique_ptr<models::Recognizer> load_recognizer(Context& ctx, const MarCheckpoint& checkpoint,
                                                    bool ema = true);

}  // namespace coamd::train
