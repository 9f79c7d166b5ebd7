// A model bundle: the networks that generation, editing and recognition use together. An
// autoencoder (with the motion statistics), a recognizer (text encoder, vocabulary, MAR, its
// statistics and training classes) and a generator (with the length predictor trained beside it),
// as three safetensors files: ae.safetensors, recognizer.safetensors, generator.safetensors in one
// directory (`coamd bundle` packs them from training checkpoints).
//
// The default bundle is trained by tools/train_default_model.sh on `coamd synth` data and
// committed under model/; the build compiles its bytes into the library, so every program, the
// C API and Python have it without a path. A build without those files has no default bundle and
// says so when one is asked for.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "generate/generate.h"
#include "io/safetensors.h"
#include "runtime/context.h"
#include "train/ae_checkpoint.h"
#include "train/gen_checkpoint.h"
#include "train/mar_checkpoint.h"

namespace coamd::generate {

// The three files; an empty path takes that file from the default bundle.
struct BundleFiles {
  std::string ae, recognizer, generator;
};
// The files of the bundle in `directory`, every one required to exist (Status::io_error naming it).
BundleFiles bundle_in(const std::string& directory);

bool has_default_bundle();

// The bytes of the file at `path`, or of the default bundle's part `part` (ae, recognizer or
// generator) when `path` is empty: what the evaluations' JSON hashes.
std::string bundle_file_bytes(const std::string& path, const std::string& part);

// Each reads its file, or the default bundle's part when `path` is empty (Status::io_error saying
// that this build has none, when it has none).
train::AeCheckpoint read_bundle_ae(const std::string& path);
train::MarCheckpoint read_bundle_recognizer(const std::string& path);
train::GenCheckpoint read_bundle_generator(const std::string& path);

struct LoadedModels {
  train::AeCheckpoint ae_checkpoint;
  train::MarCheckpoint mar_checkpoint;
  train::GenCheckpoint generator_checkpoint;
  std::unique_ptr<models::Autoencoder> ae;
  std::unique_ptr<models::Recognizer> mar;
  std::unique_ptr<models::Generator> generator;
  std::unique_ptr<models::LengthPredictor> length_predictor;  // null when the generator has none
  float cfg_scale = kPaperCfgScale;  // the generator file's sampling.cfg_scale (absent: the paper's)
  Models models() const;
};
// Reads all three files before building any network; each error names its file. Checks that the
// parts fit together (latent and text widths), since files may come from different bundles.
LoadedModels load_bundle(Context& ctx, const BundleFiles& files);

// Writes the bundle of three training checkpoints into `directory`: inference weights only
// (train::inference_weights), each file atomically, after all three were read and checked. The
// generator names its sources as the bundle's files with their digests, and no file keeps a path
// of the training machine (train.options' data directory keeps its last name), so a recipe gives
// the same bytes wherever it runs. `storage` f16 rounds the weights to half precision (half the
// size; Status::numeric_error naming the checkpoint and tensor for a weight beyond 65504); every
// bundle reader takes either. The inputs may be bundles too, to convert one. `cfg_scale`, when
// given, becomes the generator file's sampling.cfg_scale: the scale generation uses unless told
// otherwise (an input bundle's own is kept when not given).
// Returns the paths written.
std::vector<std::string> pack_bundle(const BundleFiles& checkpoints, const std::string& directory,
                                     io::FloatStorage storage, std::optional<float> cfg_scale = std::nullopt);

}  // namespace coamd::generate
