#include "train/mar_trainer.h"

#include <map>
#include <memory>
#include <sstream>

#include "data/batching.h"
#include "data/class_labels.h"
#include "data/glove.h"
#include "data/motion_split.h"
#include "runtime/error.h"
#include "train/checkpoint.h"

namespace coamd::train {
MarTrainReport train_recognizer(Context& ctx, const MarTrainOptions& o, std::ostream* progress) {
  const std::string name = "train recognizer";
  LoopOptions loop = loop_options(o, name);
  loop.adam.weight_decay = o.weight_decay;
  require(o.batch >= 2, name + ": the contrastive loss needs batches of at least 2 clips");
  require(o.max_frames >= 1, name + ": max_frames must be positive");
  // This replica's clips of each global batch (all of them when training alone).
  const Shard shard = batch_shard(o.replicas, o.batch, name);

  const data::Dataset dataset = data::load_motion_split(o.data_dir, o.split, o.limit, o.held_out_styles);
  require(!dataset.entries.empty(), name + ": no clips in split '" + o.split + "' of '" + o.data_dir + "'");
  for (const data::Entry& e : dataset.entries)
    require(!e.captions.empty(), name + ": entry '" + e.name + "' of '" + o.data_dir + "' has no caption");

  std::unique_ptr<MarCheckpoint> resumed;
  if (!o.resume.empty()) {
    resumed = std::make_unique<MarCheckpoint>(read_mar_checkpoint(o.resume));
    loop.resume = &resumed->file;
  }
  const data::EntryClasses classes =
      o.labels.empty() ? data::default_entry_classes(o.data_dir, dataset) : data::read_entry_classes(o.labels, dataset);
  if (resumed)
    require(classes.names == resumed->classes,
            name + ": the classes of '" + o.data_dir + "' are not those '" + o.resume + "' was trained on");

  std::unique_ptr<models::Recognizer> mar;
  data::NormStats stats;
  if (resumed) {
    stats = resumed->stats;
    mar = std::make_unique<models::Recognizer>(ctx, resumed->config, resumed->vocabulary, o.seed);
    if (!mar->frozen_params().entries().empty())
      load_params(ctx, resumed->file, mar->frozen_params(), mar->frozen_params().flat_params());
  } else {
    models::MarConfig config = models::MarConfig::preset(o.preset);
    if (o.dropout >= 0) config.dropout = o.dropout;
    if (o.false_negative_threshold >= 0) config.false_negative_threshold = o.false_negative_threshold;
    // The class texts' words too: labels are lemmas ("jump") where captions inflect ("jumps"),
    // and a word outside the vocabulary is UNK, which would make one-word classes identical.
    std::vector<std::string> captions = classes.names;
    for (const data::Entry& e : dataset.entries)
      for (const data::Caption& c : e.captions) captions.push_back(c.text);
    std::unique_ptr<data::Glove> glove;
    if (!o.word_vectors.empty()) {
      glove = std::make_unique<data::Glove>(data::read_glove(o.word_vectors));
      config.word_dim = glove->dim;
      config.freeze_words = o.freeze_words;
    } else {
      require(!o.freeze_words, name + ": freezing the word table needs --word-vectors");
    }
    stats = data::dataset_stats(dataset);
    mar = std::make_unique<models::Recognizer>(ctx, config, text::Vocabulary::build(captions, glove.get()), o.seed,
                                               glove.get());
  }
  const models::MarConfig& config = mar->config();
  require(dataset.skeleton && dataset.skeleton->num_joints() == config.joints,
          name + ": the dataset's skeleton does not match the model's " + std::to_string(config.joints) + " joints");
  if (!classes.names.empty()) mar->set_class_texts(classes.names);

  // Captions are tokenised once; truncation warnings go to the progress stream.
  std::map<std::string, std::vector<int32_t>> ids_of;
  for (const data::Entry& e : dataset.entries)
    for (const data::Caption& c : e.captions) {
      auto& ids = ids_of[c.text];
      if (ids.empty()) ids = mar->vocabulary().encode(c.text, config.max_tokens, progress);
    }

  data::BatchOptions batching;
  batching.batch_size = o.batch;
  batching.window = o.max_frames;
  batching.unit = 1;
  batching.seed = resumed ? checkpoint_seed(resumed->file) : o.seed;
  batching.stats = &stats;
  const data::BatchSampler sampler(dataset, batching);

  // The shard's clips; the captions and classes stay the whole batch's (the losses are its).
  const Tensor motion = make_tensor(ctx, {shard.size, o.max_frames, config.dims()}, "recognizer.batch");
  StagedUpload<float> upload_motion;
  std::vector<float> shard_motion;
  models::MarBatch batch;
  batch.motion = motion;
  // With more than one replica, the whole batch's embeddings are gathered for the losses; one
  // replica's shard is the whole batch.
  Replicas* const replicas = o.replicas && o.replicas->count() > 1 ? o.replicas : nullptr;
  models::MarShard whole;
  whole.first = shard.first;
  if (replicas) {
    whole.replicas = replicas->count();
    whole.gather = [&](const std::vector<Tensor>& mine, const std::vector<Tensor>& all) {
      gather_rows(ctx, *replicas, mine, all, name + ": the batch's embeddings");
    };
  }
  Trainable network;
  network.name = name;
  network.params = &mar->params();
  network.loss_terms = {"recognition", "text_f", "text_j", "text_b", "text_m"};
  network.batch = [&](std::mt19937_64& rng, int64_t step) {
    const data::Batch b = sampler.batch_at(step);
    const size_t clip = size_t(b.frames) * config.dims();
    shard.take(b.motion, clip, shard_motion);
    upload_motion(ctx, motion, shard_motion);
    shard.take(b.lengths, 1, batch.lengths);
    batch.captions.clear();
    batch.target_class.clear();
    batch.classes.clear();
    bool labelled = !classes.names.empty();
    for (int e : b.entries) labelled = labelled && !classes.of_entry[e].empty();
    for (int i = 0; i < b.batch; ++i) {
      batch.captions.push_back(ids_of.at(b.captions[i]));
      if (!labelled) continue;  // the recognition term needs a class for every row
      const std::vector<int>& of = classes.of_entry[b.entries[i]];
      batch.target_class.push_back(of[std::uniform_int_distribution<size_t>(0, of.size() - 1)(rng)]);
      batch.classes.push_back(of);
    }
  };
  network.forward = [&](uint64_t seed) {
    mar->forward_enqueue(batch, true, seed, replicas ? &whole : nullptr);
    const auto t = mar->loss_terms();
    return Losses{{t.begin() + 1, t.end()}, t[0]};
  };
  network.backward = [&] { mar->backward(); };
  network.sharded = true;
  network.describe = [&](io::Safetensors& f) { describe_recognizer(ctx, f, *mar, stats, classes.names); };
  network.options = {{"batch", o.batch}, {"max_frames", o.max_frames}, {"data", o.data_dir}, {"split", o.split},
                     {"labels", o.labels}, {"word_vectors", o.word_vectors}};

  MarTrainReport report;
  static_cast<LoopReport&>(report) = run_training(ctx, network, loop, progress);
  report.entries = static_cast<int>(dataset.entries.size());
  report.labelled = classes.labelled();
  report.classes = static_cast<int>(classes.names.size());
  report.vocabulary = mar->vocabulary().size();
  return report;
}

}  // namespace coamd::train
