// Training of the Multi-modal Action Recognizer with its text encoder (issue 9, model-spec §5) on
// the training loop (train/loop.h): batches of whole clips at their own lengths, zero-padded
// (data::BatchSampler), one random caption each and one random class of the clip; the loss of
// models::Recognizer (InfoNCE description terms for the fused and per-stream embeddings, the
// recognition term against the class texts); AdamW, warm-up and schedules, EMA, checkpoints
// (train/mar_checkpoint.h), --log and exact --resume as the autoencoder's.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>

#include "runtime/context.h"
#include "train/loop.h"
#include "train/mar_checkpoint.h"

namespace coamd::train {

struct MarTrainOptions : TrainOptions {  // defaults: the released recipe, AdamW 1e-4, batch 32
  std::string labels;             // class file (data/class_labels.h); empty: the directory's default
  std::string word_vectors;       // GloVe text file initialising the word table; empty: learned
  bool freeze_words = false;      // with word_vectors: keep the table fixed
  // In-batch captions more similar than this to a clip's caption are no negatives (< 0: the
  // preset's 0.8). The text tower is trained here, unlike the paper's frozen CLIP, so early on
  // (similar captions of an untrained tower) every negative may be removed; above 1: off.
  float false_negative_threshold = -1.0f;
  int max_frames = 196;           // clips are cropped to at most this many frames
  float weight_decay = 0.0f;
};

struct MarTrainReport : LoopReport {
  int entries = 0;     // training entries
  int labelled = 0;    // of those, with at least one class
  int classes = 0;
  int vocabulary = 0;  // words, the two special tokens included
};

MarTrainReport train_recognizer(Context& ctx, const MarTrainOptions& options,
                                std::ostream* progress = nullptr);

}  // namespace coamd::train
