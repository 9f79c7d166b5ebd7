#include "train/evaluator_trainer.h"

#include <memory>

#include "data/batching.h"
#include "data/motion_split.h"
#include "ops/contrastive_loss.h"
#include "runtime/error.h"
#include "runtime/splitmix.h"
#include "train/checkpoint.h"

namespace coamd::train {
namespace {

// Every word of the split's captions (GloVe rows are kept for these only) and the specials.
std::vector<std::string> caption_words(const data::Dataset& dataset) {
  std::vector<std::string> words = {"sos", "eos", "unk"};
  for (const data::Entry& e : dataset.entries)
    for (const data::Caption& c : e.captions)
      for (const auto& [word, tag] : text::tagged_words(c)) words.push_back(word);
  return words;
}

const data::Caption& caption_of(const data::Entry& entry, const std::string& text) {
  for (const data::Caption& c : entry.captions)
    if (c.text == text) return c;
  fail(Status::internal, "train evaluator: caption '" + text + "' not in entry '" + entry.name + "'");
}

}  // namespace

int mismatch_shift(uint64_t seed, int64_t step, int batch) {
  return 1 + static_cast<int>(splitmix64(splitmix64(seed) + uint64_t(step)) % uint64_t(batch - 1));
}

EvaluatorTrainReport train_evaluator(Context& ctx, const EvaluatorTrainOptions& o, std::ostream* progress) {
  const std::string name = "train evaluator";
  LoopOptions loop = loop_options(o, name);
  loop.adam.weight_decay = 0.0f;  // T2M: plain Adam
  require(o.batch >= 2, name + ": the contrastive loss needs batches of at least 2 clips");
  constexpr int kUnit = models::EvaluatorConfig::kUnitLength;
  require(o.max_frames >= kUnit && o.max_frames % kUnit == 0,
          name + ": max_frames must be a positive multiple of " + std::to_string(kUnit));
  require(o.margin > 0, name + ": the margin must be positive");
  require(o.split == "train", name + ": the evaluator trains on the training split only, not '" + o.split + "'");
  // This replica's clips of each global batch (all of them when training alone).
  const Shard shard = batch_shard(o.replicas, o.batch, name);
  Replicas* const replicas = o.replicas && o.replicas->count() > 1 ? o.replicas : nullptr;

  const data::Dataset dataset = data::load_motion_split(o.data_dir, o.split, o.limit, o.held_out_styles);
  require(!dataset.entries.empty(), name + ": no clips in split '" + o.split + "' of '" + o.data_dir + "'");
  for (const data::Entry& e : dataset.entries) {
    require(!e.captions.empty(), name + ": entry '" + e.name + "' of '" + o.data_dir + "' has no caption");
    require(e.frames >= kUnit, name + ": entry '" + e.name + "' has " + std::to_string(e.frames) +
                                   " frames, fewer than one movement step of " + std::to_string(kUnit));
  }

  std::unique_ptr<EvaluatorCheckpoint> resumed;
  if (!o.resume.empty()) {
    resumed = std::make_unique<EvaluatorCheckpoint>(read_evaluator_checkpoint(o.resume));
    loop.resume = &resumed->file;
  }
  models::EvaluatorConfig config;
  data::NormStats stats;
  std::unique_ptr<text::WordVectors> words;
  if (resumed) {
    config = resumed->config;
    stats = resumed->stats;
    words = std::make_unique<text::WordVectors>(resumed->words);
  } else {
    config = models::EvaluatorConfig::preset(o.preset);
    if (o.dropout >= 0) config.dropout = o.dropout;
    words = o.word_vectors.empty()
                ? std::make_unique<text::WordVectors>(config.word)
                : std::make_unique<text::WordVectors>(data::read_glove(o.word_vectors), caption_words(dataset));
    config.word = words->dim();
    stats = data::dataset_stats(dataset);
  }
  require(dataset.skeleton && dataset.skeleton->num_joints() * 3 == config.motion_dim,
          name + ": the dataset's skeleton does not have the evaluator's " + std::to_string(config.motion_dim / 3) +
              " joints");
  models::Evaluator evaluator(ctx, config, o.seed);

  data::BatchOptions batching;
  batching.batch_size = o.batch;
  batching.window = o.max_frames;
  batching.unit = kUnit;
  batching.seed = resumed ? checkpoint_seed(resumed->file) : o.seed;
  batching.stats = &stats;
  const data::BatchSampler sampler(dataset, batching);

  const Tensor matched = make_tensor(ctx, {1}, "evaluator.matched"),
               mismatched = make_tensor(ctx, {1}, "evaluator.mismatched"),
               d_text = make_tensor(ctx, {o.batch, config.embedding}, "evaluator.d_text"),
               d_motion = make_tensor(ctx, {o.batch, config.embedding}, "evaluator.d_motion");
  // Data-parallel: the contrastive loss pairs clip i's text with clip i + shift's motion across the
  // whole batch, so every replica gathers every shard's embeddings, computes the whole batch's
  // loss and backpropagates its own rows, times the replica count (train/loop.h: the replicas'
  // gradients sum to the whole batch's).
  const Tensor all_text = replicas ? make_tensor(ctx, {o.batch, config.embedding}, "evaluator.batch text") : Tensor(),
               all_motion = replicas ? make_tensor(ctx, {o.batch, config.embedding}, "evaluator.batch motion") : Tensor();
  data::Batch batch;
  std::vector<float> shard_motion;
  std::vector<int> shard_lengths;
  text::CaptionFeatures captions;
  int shift = 1;
  const Tensor* text_embedding = nullptr;
  const Tensor* motion_embedding = nullptr;
  Trainable network;
  network.name = name;
  network.params = &evaluator.params();
  network.loss_terms = {"matched", "mismatched"};
  network.batch = [&](std::mt19937_64&, int64_t step) {
    batch = sampler.batch_at(step);
    const size_t clip = size_t(batch.frames) * config.motion_dim;
    shard.take(batch.motion, clip, shard_motion);
    shard.take(batch.lengths, 1, shard_lengths);
    std::vector<const data::Caption*> chosen;
    for (int i = shard.first; i < shard.first + shard.size; ++i)
      chosen.push_back(&caption_of(dataset.entries[batch.entries[i]], batch.captions[i]));
    captions = text::caption_features(*words, chosen);
    shift = mismatch_shift(batching.seed, step, o.batch);
  };
  network.forward = [&](uint64_t seed) {
    text_embedding = &evaluator.encode_text(captions.words, captions.pos, captions.tokens, captions.lengths);
    motion_embedding = &evaluator.encode_motion(shard_motion, batch.frames, shard_lengths, true, seed);
    if (replicas) {
      gather_rows(ctx, *replicas, {*text_embedding, *motion_embedding}, {all_text, all_motion},
                  name + ": the batch's embeddings");
      text_embedding = &all_text;
      motion_embedding = &all_motion;
    }
    ops::contrastive_loss_forward(ctx, matched, mismatched, *text_embedding, *motion_embedding, shift, o.margin);
    return Losses{{matched, mismatched}, Tensor()};
  };
  network.backward = [&] {
    ops::contrastive_loss_backward(ctx, d_text, d_motion, *text_embedding, *motion_embedding, shift, o.margin,
                                   replicas ? static_cast<float>(replicas->count()) : 1.0f);
    evaluator.backward_text(d_text.slice(shard.first, shard.size));
    evaluator.backward_motion(d_motion.slice(shard.first, shard.size));
  };
  network.describe = [&](io::Safetensors& f) { describe_evaluator(f, evaluator, stats, *words); };
  network.sharded = true;
  network.options = {{"batch", o.batch},   {"max_frames", o.max_frames},    {"margin", o.margin},
                     {"data", o.data_dir}, {"word_vectors", o.word_vectors}};

  EvaluatorTrainReport report;
  static_cast<LoopReport&>(report) = run_training(ctx, network, loop, progress);
  report.entries = static_cast<int>(dataset.entries.size());
  report.table_words = words->table_size();
  return report;
}

}  // namespace coamd::train
