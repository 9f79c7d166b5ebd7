// Training of the autoencoder (model-spec §2): random fixed-length windows of the normalised
// training split, the three-stream loss, AdamW with warm-up then multistep decay, optional
// gradient clipping and parameter EMA, CSV logging and atomic safetensors checkpoints from which
// a run resumes exactly (bit-identical loss curve).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

#include "data/normalization.h"
#include "io/safetensors.h"
#include "models/autoencoder.h"
#include "runtime/context.h"

namespace coamd::train {

struct AeTrainOptions {
  std::string data_dir;           // HumanML3D layout, or Bandai-2 (see load_motion_split)
  std::string split = "train";
  int limit = 0;                  // > 0: only the first `limit` ids of the split
  std::string preset = "tiny";    // models::AeConfig::preset; ignored on resume (the checkpoint's)
  float dropout = -1.0f;          // < 0: the preset's
  std::string loss;               // "l1" | "smooth_l1"; empty: the preset's (l1, the paper's)
  int steps = 1000;               // total steps of the run (a resumed run continues up to it)
  int batch = 64;
  int window = 64;                // frames per sample, a multiple of 4
  float lr = 2e-4f;
  int warmup = 1000;
  std::vector<int> milestones = {150000, 250000};
  float gamma = 0.05f;
  float max_grad_norm = 0.0f;     // 0: no clipping
  float ema_decay = 0.0f;         // 0: no EMA
  uint64_t seed = 0;
  std::string out;                // checkpoint path (required)
  int checkpoint_every = 0;       // > 0: also every N steps
  std::string resume;             // checkpoint to continue from
  std::string log_csv;            // one row per logged step (appended on resume)
  int log_every = 10;
};

struct AeTrainReport {
  int64_t first_step = 0;         // the step this run started at (> 0 when resumed)
  int64_t steps = 0;              // the step count at the end
  std::vector<float> losses;      // total loss of every step this run took
  double seconds = 0;
  double steps_per_second = 0;
  int64_t windows = 0;            // distinct training windows
  int clips = 0;
};

// Runs the training; progress lines go to `progress` when it is not null. Throws coamd::Error.
AeTrainReport train_autoencoder(Context& ctx, const AeTrainOptions& options,
                                std::ostream* progress = nullptr);

// The entries of a split: a directory with index.tsv and joints.npy is the Bandai-2 dataset
// (data/bandai.h, its fixed stratified split), any other the HumanML3D layout (data/humanml3d.h).
data::Dataset load_motion_split(const std::string& dir, const std::string& split, int limit);

// A checkpoint's model part: the config, the normalisation statistics and the parameters.
struct AeCheckpoint {
  models::AeConfig config;
  data::NormStats stats;
  io::Safetensors file;
  bool has_ema() const;
};
AeCheckpoint read_ae_checkpoint(const std::string& path);
// Builds the model of a checkpoint with its parameters (the EMA ones when `ema` and present).
std::unique_ptr<models::Autoencoder> load_autoencoder(Context& ctx, const AeCheckpoint& checkpoint,
                                                      bool ema = true);

// Normalisation statistics as the JSON kept in checkpoint metadata.
std::string stats_to_json(const data::NormStats& stats);
data::NormStats stats_from_json(const std::string& json, const std::string& source);

}  // namespace coamd::train
