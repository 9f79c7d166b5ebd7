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

struct AeTrainOptions : TrainOptions {
  AeTrainOptions() {  // the released recipe (model-spec §2)
    batch = 64;
    lr = 2e-4f;
    warmup = 1000;
    schedule = "multistep";
    milestones = {150000, 250000};
    gamma = 0.05f;
  }
  std::string loss;               // "l1" | "smooth_l1"; empty: the preset's (l1, the paper's)
  int window = 64;                // frames per sample, a multiple of 4
  int width = 0;                  // hidden conv channels; 0: the preset's
  int latent = 0;                 // latent channels; 0: the preset's
};

struct AeTrainReport : LoopReport {
  int64_t windows = 0;            // distinct training windows
  int clips = 0;
};

// Runs the training; progress lines go to `progress` when it is not null. Throws coamd::Error.
AeTrainReport train_autoencoder(Context& ctx, const AeTrainOptions& options,
                                std::ostream* progress = nullptr);

}  // namespace coamd::train
