#include "train/gen_trainer.h"

#include <algorithm>
#include <memory>
#include <ostream>

#include "data/motion_split.h"
#include "ops/philox.h"
#include "runtime/error.h"
#include "train/ae_checkpoint.h"
#include "train/checkpoint.h"
#include "train/gen_inputs.h"
#include "train/mar_checkpoint.h"

namespace coamd::train {
namespace {

// The length predictor's dropout stream of a step seed, apart from the generator's (GeneratorStream).
constexpr uint64_t kLengthDropoutStream = 64;
// The held-out batches' fixed mask, time and noise seeds: every evaluation sees the same draws.
constexpr uint64_t kEvalSeed = 0x6576616c;

size_t pick(std::mt19937_64& rng, size_t n) { return static_cast<size_t>(rng() % n); }

// The latents, captions and lengths one split gives the generator.
struct SplitInputs {
  data::Dataset dataset;
  EntryLatents latents;
  CaptionEmbeddings text;
  std::vector<int> usable;  // entries with a token and a caption
};

SplitInputs split_inputs(Context& ctx, data::Dataset dataset, const AeCheckpoint& ae, const std::string& ae_digest,
                         const MarCheckpoint& text, const std::string& text_digest, int max_frames, int encode_batch,
                         const std::string& cache_dir, const std::string& split, bool* latents_cached,
                         bool* text_cached) {
  SplitInputs s;
  s.dataset = std::move(dataset);
  s.latents = entry_latents(ctx, ae, ae_digest, s.dataset, max_frames, encode_batch, cache_dir, "latents-" + split,
                            latents_cached);
  s.text = caption_embeddings(ctx, text, text_digest, s.dataset, cache_dir, "text-" + split, text_cached);
  for (int e = 0; e < static_cast<int>(s.dataset.entries.size()); ++e)
    if (s.latents.tokens[e] > 0 && !s.dataset.entries[e].captions.empty()) s.usable.push_back(e);
  return s;
}

// Sample b of a batch: `tokens` latent tokens of entry e from token `offset` on, with a caption.
void put_sample(models::GeneratorBatch& batch, int b, const SplitInputs& s, int e, int offset, int tokens,
                const std::string& caption) {
  const int D = s.latents.channels, C = s.text.dims;
  std::fill_n(batch.latents.begin() + size_t(b) * batch.length * D, size_t(batch.length) * D, 0.0f);
  std::copy_n(s.latents.row(e, offset), size_t(tokens) * D, batch.latents.begin() + size_t(b) * batch.length * D);
  batch.lengths[b] = tokens;
  std::copy_n(s.text.row(caption), C, batch.text.begin() + size_t(b) * C);
}

models::GeneratorBatch empty_batch(int B, int L, int D, int C) {
  models::GeneratorBatch g;
  g.batch = B;
  g.length = L;
  g.latents.assign(size_t(B) * L * D, 0.0f);
  g.lengths.assign(B, 1);
  g.text.assign(size_t(B) * C, 0.0f);
  return g;
}

// The held-out split: `preferred`, else the test split; none when neither loads or has entries.
bool load_heldout(const std::string& dir, const std::string& preferred, std::string& split, data::Dataset& out) {
  for (const std::string& candidate : {preferred, std::string("test")}) {
    try {
      out = data::load_motion_split(dir, candidate, 0);
    } catch (const Error&) {
      continue;  // no such split file: try the next
    }
    if (!out.entries.empty()) {
      split = candidate;
      return true;
    }
  }
  return false;
}

}  // namespace

GenTrainReport train_generator(Context& ctx, const GenTrainOptions& o, std::ostream* progress) {
  const std::string name = "train generator";
  LoopOptions loop = loop_options(o, name);
  loop.adam.weight_decay = o.weight_decay;
  require(!o.ae.empty() && !o.text.empty(), name + ": an autoencoder (--ae) and a text encoder (--text) are required");
  require(o.batch > 0 && o.max_frames >= 4 && o.eval_samples >= 0 && o.encode_batch > 0,
          name + ": batch and encode batch must be positive, max_frames at least 4, eval_samples not negative");
  // This replica's samples of each global batch (all of them when training alone).
  const Shard shard = batch_shard(o.replicas, o.batch, name);

  // The checkpoints first: a bad one stops the run before any data is read or any cache written.
  const AeCheckpoint ae = read_ae_checkpoint(o.ae);
  const MarCheckpoint text = read_mar_checkpoint(o.text);
  std::unique_ptr<GenCheckpoint> resumed;
  GenCheckpoint parts;
  int max_frames = o.max_frames;
  if (!o.resume.empty()) {
    resumed = std::make_unique<GenCheckpoint>(read_gen_checkpoint(o.resume));
    loop.resume = &resumed->file;
    parts.config = resumed->config;
    parts.has_length_predictor = resumed->has_length_predictor;
    parts.length_predictor = resumed->length_predictor;
    parts.max_tokens = resumed->max_tokens;
    max_frames = resumed->max_frames;
  } else {
    parts.config = models::GeneratorConfig::preset(o.preset);
    if (o.dropout >= 0) {
      models::MaskedTransformerConfig& t = parts.config.transformer;
      t.dropout = t.attention_dropout = t.residual_dropout = o.dropout;
    }
    parts.has_length_predictor = o.length_predictor;
    parts.max_frames = o.max_frames;
  }
  const models::MaskedTransformerConfig& t = parts.config.transformer;
  const std::string generator_name = resumed ? "'" + o.resume + "'" : "preset '" + o.preset + "'";
  require(ae.config.latent == t.channels, name + ": the autoencoder '" + o.ae + "' has " +
                                              std::to_string(ae.config.latent) + " latent channels, the generator (" +
                                              generator_name + ") takes " + std::to_string(t.channels));
  require(text.config.embed == t.condition, name + ": the text encoder '" + o.text + "' gives " +
                                                std::to_string(text.config.embed) + "-wide embeddings, the generator (" +
                                                generator_name + ") takes " + std::to_string(t.condition));
  parts.ae = {o.ae, digest_file(o.ae), ae.config.latent};
  parts.text_encoder = {o.text, digest_file(o.text), text.config.embed};
  if (resumed) {
    require(resumed->ae.digest == parts.ae.digest,
            name + ": '" + o.resume + "' was trained on another autoencoder than '" + o.ae + "'");
    require(resumed->text_encoder.digest == parts.text_encoder.digest,
            name + ": '" + o.resume + "' was trained on another text encoder than '" + o.text + "'");
  }

  data::Dataset dataset = data::load_motion_split(o.data_dir, o.split, o.limit);
  require(!dataset.entries.empty(), name + ": no clips in split '" + o.split + "' of '" + o.data_dir + "'");
  require(dataset.skeleton && dataset.skeleton->num_joints() == ae.config.joints,
          name + ": the dataset's skeleton does not match the autoencoder's " + std::to_string(ae.config.joints) +
              " joints ('" + o.ae + "')");
  require(std::any_of(dataset.entries.begin(), dataset.entries.end(),
                      [&](const data::Entry& e) { return std::min(e.frames, max_frames) >= 4 && !e.captions.empty(); }),
          name + ": no entry of split '" + o.split + "' of '" + o.data_dir + "' has 4 frames and a caption");
  data::Dataset heldout_data;
  std::string heldout_split;
  const bool heldout = o.eval_every > 0 && o.eval_samples > 0 &&
                       load_heldout(o.data_dir, o.eval_split, heldout_split, heldout_data);

  const std::string cache_dir = o.cache_dir.empty() ? o.out + ".cache" : o.cache_dir;
  GenTrainReport report;
  const SplitInputs train = split_inputs(ctx, std::move(dataset), ae, parts.ae.digest, text, parts.text_encoder.digest,
                                         max_frames, o.encode_batch, cache_dir, o.split, &report.latents_cached,
                                         &report.text_cached);
  if (!resumed) {
    parts.max_tokens = 1;
    for (int e : train.usable) parts.max_tokens = std::max(parts.max_tokens, train.latents.tokens[e]);
    parts.length_predictor.input = t.condition;
    parts.length_predictor.classes = parts.max_tokens + 1;  // class k: k tokens
  }
  const int L = parts.max_tokens, B = o.batch, D = t.channels, C = t.condition;
  SplitInputs held;
  if (heldout)
    held = split_inputs(ctx, std::move(heldout_data), ae, parts.ae.digest, text, parts.text_encoder.digest,
                        4 * L, o.encode_batch, cache_dir, heldout_split, nullptr, nullptr);
  if (progress)
    *progress << name << ": " << train.usable.size() << " entries (latents " << (report.latents_cached ? "cached" : "encoded")
              << ", captions " << (report.text_cached ? "cached" : "embedded") << " in " << cache_dir << ")"
              << (held.usable.empty() ? std::string() : ", held-out " + heldout_split + " " + std::to_string(held.usable.size()))
              << std::endl;

  models::Generator gen(ctx, parts.config, o.seed);
  std::unique_ptr<models::LengthPredictor> lengths;
  if (parts.has_length_predictor)
    lengths = std::make_unique<models::LengthPredictor>(ctx, parts.length_predictor, o.seed + 1);

  // The shard's samples; the whole batch's lengths give every replica the whole batch's mask.
  models::GeneratorBatch batch = empty_batch(shard.size, L, D, C);
  std::vector<int> targets(shard.size);
  models::GeneratorShard whole;
  whole.lengths.assign(B, 1);
  whole.first = shard.first;
  whole.replicas = o.replicas ? o.replicas->count() : 1;
  Trainable network;
  network.name = name;
  network.params = &gen.params();
  network.loss_terms = {"flow"};
  if (lengths) {
    network.loss_terms.push_back("length");
    network.parts.push_back({kLengthPrefix, &lengths->params()});
  }
  network.batch = [&](std::mt19937_64& rng, int64_t) {
    for (int b = 0; b < B; ++b) {
      const int e = train.usable[pick(rng, train.usable.size())];
      const int m = std::min(train.latents.tokens[e], L);
      const int n = m > 1 && pick(rng, 3) == 0 ? m - 1 : m;  // spec §3.2: one unit less with p 1/3
      const int offset = static_cast<int>(pick(rng, size_t(m - n + 1)));
      const auto& captions = train.dataset.entries[e].captions;
      const std::string& caption = captions[pick(rng, captions.size())].text;
      whole.lengths[b] = n;
      const int own = b - shard.first;
      if (own < 0 || own >= shard.size) continue;
      put_sample(batch, own, train, e, offset, n, caption);
      targets[own] = m;
    }
  };
  network.forward = [&](uint64_t seed) {
    gen.forward(batch, seed, true, whole);
    if (!lengths) return Losses{{gen.loss()}, Tensor{}};
    lengths->forward(batch.text, targets, true, ops::philox::derive_seed(seed, kLengthDropoutStream), shard.first);
    return Losses{{gen.loss(), lengths->loss()}, gen.loss()};  // the logged loss: the flow loss
  };
  network.backward = [&] {
    gen.backward();
    if (lengths) lengths->backward();
  };
  network.describe = [&](io::Safetensors& f) { describe_generator(f, parts); };
  network.sharded = true;
  network.draws_whole_batch = true;  // the masks, corruptions and flow draws are the whole batch's
  network.options = {{"batch", B}, {"data", o.data_dir}, {"split", o.split}, {"max_frames", max_frames},
                     {"eval_split", heldout_split}, {"eval_samples", o.eval_samples}};

  // Held-out batches: whole entries with their first caption, the same every evaluation.
  std::vector<models::GeneratorBatch> held_batches;
  std::vector<std::vector<int>> held_targets;
  if (!held.usable.empty()) {
    const int samples = std::min<int>(o.eval_samples, static_cast<int>(held.usable.size()));
    for (int first = 0; first < samples; first += B) {
      held_batches.push_back(empty_batch(B, L, D, C));
      held_targets.emplace_back(B);
      for (int b = 0; b < B; ++b) {
        const int e = held.usable[(first + b) % held.usable.size()];
        const int m = std::min(held.latents.tokens[e], L);
        put_sample(held_batches.back(), b, held, e, 0, m, held.dataset.entries[e].captions.front().text);
        held_targets.back()[b] = m;
      }
    }
    network.eval_terms = {"heldout_flow"};
    if (lengths) network.eval_terms.push_back("heldout_length");
    network.evaluate = [&] {
      double flow = 0, length = 0;
      for (size_t k = 0; k < held_batches.size(); ++k) {
        gen.forward(held_batches[k], ops::philox::derive_seed(kEvalSeed, k), false);
        flow += gen.read_loss();
        if (!lengths) continue;
        lengths->forward(held_batches[k].text, held_targets[k], false, 0);
        length += lengths->read_loss();
      }
      const double n = static_cast<double>(held_batches.size());
      std::vector<float> values{static_cast<float>(flow / n)};
      if (lengths) values.push_back(static_cast<float>(length / n));
      return values;
    };
  }

  static_cast<LoopReport&>(report) = run_training(ctx, network, loop, progress);
  report.entries = static_cast<int>(train.usable.size());
  report.eval_entries = static_cast<int>(held.usable.size());
  report.eval_split = held.usable.empty() ? "" : heldout_split;
  report.transformer_parameters = gen.transformer_parameters();
  report.head_parameters = gen.head_parameters();
  report.length_parameters = lengths ? lengths->params().parameter_count() : 0;
  return report;
}

}  // namespace coamd::train
