// Generator checkpoints (train/checkpoint.h's layout, format "coamd-gen-1"): the config JSON and
// the parameters (transformer and flow head in one store). The text condition is the recognizer's
// text embedding (Recognizer::encode_text), so the generator carries no text encoder: a trainer
// records the recognizer checkpoint it trained against in train.options ("recognizer").
#pragma once

#include <memory>
#include <string>

#include "io/safetensors.h"
#include "models/generator.h"
#include "runtime/context.h"

namespace coamd::train {

inline constexpr const char* kGeneratorFormat = "coamd-gen-1";

struct GeneratorCheckpoint {
  models::GeneratorConfig config;
  io::Safetensors file;
};

// What Trainable::describe of a generator trainer adds: format and config.
void describe_generator(io::Safetensors& file, const models::Generator& generator);
// describe_generator plus the parameters, written atomically: a model saved outside the loop.
void save_generator(Context& ctx, const std::string& path, const models::Generator& generator);

// Status::format_error naming the file when it is not a generator checkpoint.
GeneratorCheckpoint read_generator_checkpoint(const std::string& path);
// The model of a checkpoint with its parameters (the EMA ones when `ema` and present).
std::unique_ptr<models::Generator> load_generator(Context& ctx, const GeneratorCheckpoint& checkpoint,
                                                  bool ema = true);

}  // namespace coamd::train
