// Generator checkpoints (train/checkpoint.h's layout, format "coamd-gen-1"): the generator's
// parameters (and EMA: what sampling uses), with the length predictor trained beside it under
// "length." when the run had one. Metadata besides the shared parts:
//   config            models::GeneratorConfig JSON
//   length_predictor  models::LengthPredictorConfig JSON (absent: no length predictor)
//   ae                {"path", "digest", "latent"}: the frozen autoencoder the latents came from
//   text_encoder      {"path", "digest", "embed"}: the recognizer whose text tower (eval::embed_texts,
//                     unit-length rows) gave the conditions
//   max_tokens        the longest latent sequence of training (length predictor classes 0 .. max_tokens)
//   max_frames        the frames of an entry the latents were encoded from, at most
#pragma once

#include <memory>
#include <string>

#include "io/safetensors.h"
#include "models/generator.h"
#include "models/length_predictor.h"
#include "runtime/context.h"

namespace coamd::train {

inline constexpr const char* kGenFormat = "coamd-gen-1";
inline constexpr const char* kLengthPrefix = "length.";

// A frozen network a generator was trained on: the checkpoint file and a digest of its bytes.
struct FrozenSource {
  std::string path, digest;
  int width = 0;  // the autoencoder's latent channels, the text encoder's embedding size
};

struct GenCheckpoint {
  models::GeneratorConfig config;
  bool has_length_predictor = false;
  models::LengthPredictorConfig length_predictor;
  FrozenSource ae, text_encoder;
  int max_tokens = 49;
  int max_frames = 196;
  io::Safetensors file;
};

// The generator's own metadata (format, config, length predictor, frozen sources, max_tokens).
void describe_generator(io::Safetensors& file, const GenCheckpoint& parts);
// describe_generator plus the generator's parameters, written atomically: a model saved outside
// the loop (tests, tools); `parts.config` is taken from the generator.
void save_generator(Context& ctx, const std::string& path, const models::Generator& generator,
                    GenCheckpoint parts);
// Status::format_error naming the file when it is not a generator checkpoint or its parts disagree.
GenCheckpoint read_gen_checkpoint(const std::string& path);
// The same from a file already parsed (`file.source()` names it in errors).
GenCheckpoint gen_checkpoint(io::Safetensors file);
// The models of a checkpoint with their parameters (the EMA ones when `ema` and present).
std::unique_ptr<models::Generator> load_generator(Context& ctx, const GenCheckpoint& checkpoint, bool ema = true);
// Status::invalid_argument naming the file when it has no length predictor.
std::unique_ptr<models::LengthPredictor> load_length_predictor(Context& ctx, const GenCheckpoint& checkpoint,
                                                               bool ema = true);

}  // namespace coamd::train
