// The one training loop of every network (autoencoder, recognizer, generator, length predictor,
// evaluator). The loop owns everything that is not the network: the host generator that draws
// batches, AdamW and its learning-rate schedule, the parameter EMA, the per-step seed of the
// network's device randomness, loss read-back without stalling the queue, the CSV log, progress
// lines, atomic checkpoints (train/checkpoint.h) and exact resume: a run resumed from any of its
// checkpoints reproduces the uninterrupted run's losses and final checkpoint bit for bit.
//
// A network supplies a Trainable: its parameters, how to draw and upload a batch, and its forward
// (with the loss) and backward passes, all enqueued on the device without reading back. Step s:
//   batch(rng, s); params.zero_grads; losses = forward(step_seed(seed, s)); backward();
//   AdamW step at schedule.at(s); EMA update (each of the stores: params and every part's);
//   every eval_every steps, evaluate().
// Building a trainer on it (see train/ae_trainer.cpp, mar_trainer.cpp and gen_trainer.cpp):
//   1. Derive the trainer's options from TrainOptions and turn them into LoopOptions
//      (loop_options, which checks them), load the data; when resuming, read the checkpoint first
//      (read_checkpoint) and take the network's config (and statistics) from it.
//   2. Build the network with its ParamStore; keep frozen parts (a pretrained autoencoder or
//      text encoder under a generator, a frozen word table) in stores of their own: only `params`
//      is optimised and checkpointed by the loop; `describe` saves what else loading needs.
//   3. Fill a Trainable whose callbacks capture the network and its device batch tensors.
//      Randomness on the device (dropout masks, diffusion noise and times) comes from the step
//      seed only, host-side choices (which clips, crops, captions) from `rng` or the step only:
//      that is what makes resume exact.
//   4. run_training(); a fresh run starts from the network's initial parameters.
// Data-parallel (train/replicas.h): with LoopOptions::replicas every replica runs this loop on its
// own context with the same options. A network that supports it sets Trainable::sharded and builds
// itself for its shard (batch_shard) of the global batch: `batch` still draws the whole global
// batch from `rng` (so every replica's generator stays the run's) and uploads only its shard. After
// the backward pass the flat gradients of every store are summed over the replicas in one call and
// divided by their count: a shard's loss is the mean over its samples, so the mean of the shards'
// gradients is the whole batch's. The logged losses are the replicas' mean too. Device randomness
// of replica r > 0 comes from a seed of its own (shards draw apart, not the whole batch's draws),
// unless the network sets Trainable::draws_whole_batch.
// A loss that is a mean over something other than the samples (the generator's masked tokens,
// whose count differs between shards) is not the mean of the shards' means: such a network
// weights its shard's loss itself, to replicas x (its share of the whole batch's count) x its
// mean (models::GeneratorShard), so that the loop's plain mean is still the whole batch's loss and
// gradient; the counts come from the whole batch, which every replica draws on the host.
// A loss over the whole batch that no shard can compute alone (the recognizer's InfoNCE: every
// clip's negatives are the batch's other captions) gathers every replica's embeddings
// (all_gather), computes the whole batch's loss on every replica and backpropagates only its own
// rows: the whole batch's gradient is then the SUM of the replicas' gradients, so such a network
// scales its gradient by the replica count (models::MarShard) to undo the loop's division. The rule
// for any network: the replicas' gradients, divided by their count, sum to the whole batch's.
// Replica 0 alone logs, evaluates and writes checkpoints; a checkpoint resumes on any replica count
// that divides the batch.
#pragma once

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "io/safetensors.h"
#include "runtime/context.h"
#include "train/optimizer.h"
#include "train/replicas.h"
#include "train/schedule.h"

namespace coamd::train {

// What a forward pass leaves on the device: its loss terms, one [1] tensor each in the order of
// Trainable::loss_terms, and the loss itself ([1]) when it is not their plain sum (weighted terms);
// empty total: the loop sums the terms. Alive until backward returns.
struct Losses {
  std::vector<Tensor> terms;
  Tensor total;
};

struct Trainable {
  std::string name;                     // prefixes errors and names device buffers ("train ae")
  ParamStore* params = nullptr;         // what AdamW updates and checkpoints store
  std::vector<std::string> loss_terms;  // names of the loss terms (log columns)
  // Draws step `step`'s batch from `rng` (or as a function of the step, data::BatchSampler's
  // batch_at) and hands it to the device (StagedUpload: no wait).
  std::function<void(std::mt19937_64& rng, int64_t step)> batch;
  // Enqueues the forward pass in training mode on the last batch, device randomness drawn from
  // `step_seed`; returns its losses on the device.
  std::function<Losses(uint64_t step_seed)> forward;
  // Enqueues the gradient of the loss, accumulated (+=) into params' gradients.
  std::function<void()> backward;
  // Adds what loading the network needs: metadata "format" (required) and "config", statistics
  // (put_stats), a vocabulary...
  std::function<void(io::Safetensors&)> describe;
  // The network's run settings (batch, data...), recorded in train.options beside the loop's.
  nlohmann::json options = nlohmann::json::object();
  // Further networks trained on the same steps beside `params` (a length predictor under a
  // generator): forward and backward cover them too; each has its own AdamW (its own gradient
  // clipping), EMA and checkpoint tensors, named with its prefix.
  struct Part {
    std::string prefix;  // "length." -> tensors "length.<entry>", "ema.length.<entry>", "length.optim.m"
    ParamStore* params = nullptr;
  };
  std::vector<Part> parts;
  // A held-out evaluation, run every LoopOptions::eval_every steps and at the end on the current
  // (raw) parameters: one value per name of eval_terms, logged beside the training losses. It must
  // not touch `rng` or the parameters' state, so that resume stays exact.
  std::vector<std::string> eval_terms;
  std::function<std::vector<float>()> evaluate;
  // Built for its shard of the global batch (batch_shard of LoopOptions::replicas): what training
  // with more than one replica requires.
  bool sharded = false;
  // The network draws its shard's part of the whole batch's device randomness itself: forward gets
  // the run's step seed on every replica (not one of the replica's own), so that N replicas compute
  // the one-process gradient (models::GeneratorShard).
  bool draws_whole_batch = false;
};

struct LoopOptions {
  int64_t steps = 0;                 // total steps of the run (a resumed run continues up to it)
  LrSchedule schedule;
  AdamWConfig adam;                  // its defaults (0.9, 0.99) are every released recipe's betas
  float ema_decay = 0.0f;            // 0: no EMA
  uint64_t seed = 0;                 // of the host generator and the step seeds; ignored on resume
  std::string out;                   // checkpoint path (required)
  int checkpoint_every = 0;          // > 0: also every N steps
  const io::Safetensors* resume = nullptr;  // the checkpoint to continue from (read_checkpoint)
  std::string log_csv;               // one row per logged step (appended on resume)
  int log_every = 10;                // steps between log rows and progress lines; 0: none
  int eval_every = 0;                // steps between held-out evaluations (Trainable::evaluate); 0: none
  Replicas* replicas = nullptr;      // data-parallel: this process's replica of the run; null: alone
};

// The settings every trainer takes from its user (one flag each: tools/coamd/main.cpp adds them
// to every `train` subcommand); a trainer's options derive from it and set their own defaults.
struct TrainOptions {
  std::string data_dir;           // HumanML3D layout, or Bandai-2 (data/motion_split.h)
  std::string split = "train";
  int limit = 0;                  // > 0: only the first `limit` ids of the split
  std::vector<std::string> held_out_styles;  // Bandai-2: the leave-styles-out split
  std::string preset = "tiny";    // the model's preset; ignored on resume (the checkpoint's)
  float dropout = -1.0f;          // < 0: the preset's
  int steps = 1000;               // total steps of the run (a resumed run continues up to it)
  int batch = 32;
  float lr = 1e-4f;
  int warmup = 0;                 // linear warm-up steps
  std::string schedule = "constant";  // after the warm-up: constant | multistep | cosine (to 0 at steps)
  std::vector<int> milestones;    // multistep: absolute steps where the lr is multiplied by gamma
  float gamma = 0.1f;
  float max_grad_norm = 0.0f;     // 0: no clipping
  float ema_decay = 0.0f;         // 0: no EMA
  uint64_t seed = 0;
  std::string out;                // checkpoint path (required)
  int checkpoint_every = 0;       // > 0: also every N steps
  std::string resume;             // checkpoint to continue from
  std::string log_csv;            // one row per logged step (appended on resume)
  int log_every = 10;
  int eval_every = 0;             // steps between held-out evaluations, for trainers that have one
  Replicas* replicas = nullptr;   // data-parallel training (train/replicas.h); null: this process alone
};

// The loop's options from a trainer's: the schedule, clipping, EMA, seed, files and intervals;
// AdamW's betas and weight decay are the trainer's to set, and `resume` once it has read the
// checkpoint. Status::invalid_argument (prefixed by `name`) for an unknown schedule or options
// no run can use.
LoopOptions loop_options(const TrainOptions& options, const std::string& name);

struct LoopReport {
  int64_t first_step = 0;     // the step this run started at (> 0 when resumed)
  int64_t steps = 0;          // the step count at the end
  std::vector<float> losses;  // the loss of every step this run took
  // The held-out evaluations of this run: the step after which each ran, and its values.
  std::vector<int64_t> eval_steps;
  std::vector<std::vector<float>> evals;
  double seconds = 0;
  double steps_per_second = 0;
  int replicas = 1;                // data-parallel replicas that trained it
  // Of `seconds`: summing gradients over the replicas (read, sum, write, and waiting for the slowest
  // replica), in every step but the first (which waits out their unequal start-up).
  double sum_seconds = 0;
};

// Status::invalid_argument (prefixed by `name`) for options no run can use; run_training checks
// them too, a trainer calls it before loading data.
void check_loop_options(const LoopOptions& options, const std::string& name);

// The seed of step `step`'s device randomness: a function of (seed, step) only.
uint64_t step_seed(uint64_t seed, int64_t step);

// Trains up to options.steps and writes the final checkpoint (also every checkpoint_every steps).
// A non-finite loss throws Status::numeric_error naming its step, before any later checkpoint is
// written. Progress lines go to `progress` when it is not null.
LoopReport run_training(Context& ctx, Trainable& network, const LoopOptions& options,
                        std::ostream* progress = nullptr);

}  // namespace coamd::train
