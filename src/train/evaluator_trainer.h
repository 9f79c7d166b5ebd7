// Training of the evaluation suite's text-motion evaluator (issue 12, model-spec 6.1) on the
// training loop (train/loop.h): batches of whole clips up to max_frames (lengths in whole
// movement steps of 4 frames, zero-padded; data::BatchSampler), one random caption each as word
// vectors and POS one-hots (text/caption_features.h); the loss is T2M's margin contrastive loss
// (ops/contrastive_loss.h) between the text and motion embeddings of each batch, matched pairs
// against motions shifted by a random 1..B-1 rows, margin 10. T2M pre-trains its movement
// encoder as an autoencoder and keeps it fixed here; this trains all of it contrastively.
//
// The evaluator must be independent of the recognizer that guides generation: its own
// architecture, no parameter or word table shared, its own seed (by default not the other
// trainers' 0). Scoring guided samples with the guide itself would reward the guidance, not the
// motion. It trains on the training split only.
#pragma once

#include <iosfwd>
#include <string>

#include "runtime/context.h"
#include "train/evaluator_checkpoint.h"
#include "train/loop.h"

namespace coamd::train {

inline constexpr uint64_t kEvaluatorSeed = 12;

struct EvaluatorTrainOptions : TrainOptions {  // defaults: T2M's, Adam 1e-4, batch 32
  EvaluatorTrainOptions() { seed = kEvaluatorSeed; }
  std::string word_vectors;  // GloVe text file; empty: hashed vectors of 300 values per word
  int max_frames = 196;      // clips are cropped to at most this many frames (a multiple of 4)
  float margin = 10.0f;      // of the mismatched pairs' hinge
};

struct EvaluatorTrainReport : LoopReport {
  int entries = 0;
  int table_words = 0;  // words with a GloVe vector (0 without GloVe)
};

// The rows by which step `step`'s motions are shifted into mismatched pairs, in [1, batch): a
// function of the run's seed and the step only (so resume is exact).
int mismatch_shift(uint64_t seed, int64_t step, int batch);

EvaluatorTrainReport train_evaluator(Context& ctx, const EvaluatorTrainOptions& options,
                                     std::ostream* progress = nullptr);

}  // namespace coamd::train
