// Training of the autoencoder (model-spec §2) on the training loop (train/loop.h): random
// fixed-length windows of the normalised training split (data/windows.h), the three-stream loss,
// AdamW with warm-up then multistep decay, optional gradient clipping and parameter EMA, CSV
// logging and atomic checkpoints (train/ae_checkpoint.h) from which a run resumes exactly.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "runtime/context.h"
#include "train/ae_checkpoint.h"
#include "train/loop.h"

namespace coamd::train {

struct AeTrainOptions {
  std::string data_dir;           // HumanML3D layout, or Bandai-2 (data/motion_split.h)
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

struct AeTrainReport : LoopReport {
  int64_t windows = 0;            // distinct training windows
  int clips = 0;
};

// Runs the training; progress lines go to `progress` when it is not null. Throws coamd::Error.
AeTrainReport train_autoencoder(Context& ctx, const AeTrainOptions& options,
                                std::ostream* progress = nullptr);

}  // namespace coamd::train
