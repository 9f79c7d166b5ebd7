// Training of the generator (issue 10, paper §3.2, model-spec §3.2) on the training loop
// (train/loop.h), over a frozen autoencoder and a frozen text encoder (train/gen_inputs.h: their
// latents and caption embeddings are computed once and cached beside the output). Each sample is
// one entry with one random caption; length augmentation (spec §3.2) on the cached tokens: the
// entry's own m tokens (p 2/3) or m - 1 (p 1/3) at a random token offset. The released code crops
// in frames at any offset and encodes the crop; with latents encoded once per clip the crop moves
// by whole tokens (4 frames). AdamW (0.9, 0.99, wd 1e-5), warm-up and step decay, EMA (what the
// checkpoint's sampling weights are), clipping, --log, progress and exact --resume as every trainer;
// the length predictor (models/length_predictor.h) is trained on the same steps and saved in the
// same checkpoint (train/gen_checkpoint.h); a held-out flow loss on another split every eval_every steps.
// Data-parallel (LoopOptions::replicas, `mpirun -np N coamd train generator`): each replica trains
// its shard of every global batch with the whole batch's masks and flow draws and a loss weighted
// by its share of the batch's masked tokens (models::GeneratorShard): N replicas follow the one
// process with the same global batch to fp32 rounding (dropout 0; the transformer's dropout masks
// are each shard's own).
#pragma once

#include <iosfwd>
#include <string>

#include "runtime/context.h"
#include "train/gen_checkpoint.h"
#include "train/loop.h"

namespace coamd::train {

struct GenTrainOptions : TrainOptions {
  GenTrainOptions() {  // the released recipe (model-spec §3.2)
    batch = 64;
    lr = 2e-4f;
    warmup = 2000;
    schedule = "multistep";
    milestones = {50000};
    gamma = 0.1f;
    ema_decay = 0.9999f;
    eval_every = 500;
  }
  std::string ae;                 // autoencoder checkpoint (required)
  std::string text;               // recognizer checkpoint: its text tower (required)
  bool length_predictor = true;   // train the length predictor beside the generator
  int max_frames = 196;           // longer entries are cut to this many frames
  float weight_decay = 1e-5f;
  std::string eval_split = "val"; // held-out flow loss; a missing or empty split: the test split
  int eval_samples = 256;         // held-out entries evaluated (whole batches, wrapped around)
  int encode_batch = 32;          // clips per autoencoder pass when encoding the latents
  std::string cache_dir;          // empty: <out>.cache
};

struct GenTrainReport : LoopReport {
  int entries = 0;                 // training entries with at least one token
  int eval_entries = 0;            // held-out ones
  std::string eval_split;          // the split they came from ("" without one)
  bool latents_cached = false;     // the training latents were read from the cache
  bool text_cached = false;        // the caption embeddings too
  int64_t transformer_parameters = 0, head_parameters = 0, length_parameters = 0;
};

GenTrainReport train_generator(Context& ctx, const GenTrainOptions& options, std::ostream* progress = nullptr);

}  // namespace coamd::train
