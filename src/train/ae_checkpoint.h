// Autoencoder checkpoints (train/checkpoint.h's layout, format "coamd-ae-1"): what evaluation,
// the generator and the CLI need to rebuild a trained autoencoder.
#pragma once

#include <memory>
#include <string>

#include "data/normalization.h"
#include "io/safetensors.h"
#include "models/autoencoder.h"
#include "runtime/context.h"

namespace coamd::train {

inline constexpr const char* kAeFormat = "coamd-ae-1";

// A checkpoint's model part: the config, the normalisation statistics and the parameters.
struct AeCheckpoint {
  models::AeConfig config;
  data::NormStats stats;
  io::Safetensors file;
  bool has_ema() const;
};
// Status::format_error naming the file when it is not an autoencoder checkpoint or its parts
// disagree.
AeCheckpoint read_ae_checkpoint(const std::string& path);
// The same from a file already parsed (`file.source()` names it in errors).
AeCheckpoint ae_checkpoint(io::Safetensors file);
// Builds the model of a checkpoint with its parameters (the EMA ones when `ema` and present).
// The model part of a checkpoint (format, config, statistics, parameters), written atomically: a
// model saved outside the training loop (tests, conversions).
void save_autoencoder(Context& ctx, const std::string& path, const models::Autoencoder& ae,
                      const data::NormStats& stats);
std::unique_ptr<models::Autoencoder> load_autoencoder(Context& ctx, const AeCheckpoint& checkpoint,
                                                      bool ema = true);

}  // namespace coamd::train
