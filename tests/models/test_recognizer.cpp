// models::Recognizer (the MAR's motion towers, the text encoder, the description and recognition
// losses, the guidance score) against ref::recognizer on micro configurations with a padded batch
// (frames and tokens): losses, embeddings and every parameter gradient (accumulated onto what the
// store held), the guidance score and dS/dx; the reference's gradients against central finite
// differences; false-negative removal on constructed captions; preset parameter counts (model-spec
// §5); determinism by seed; bad input.
#include <sstream>

#include "model_test.h"
#include "models/recognizer.h"
#include "ref/cosine_similarity.h"
#include "ref/info_nce.h"
#include "ref/recognizer.h"
#include "train/optimizer.h"

namespace coamd::test {
namespace {

using models::MarConfig;
using models::Recognizer;

MarConfig micro_config(int word_dim, bool freeze, float dropout) {
  MarConfig c;
  c.width = 8, c.heads = 2, c.ffn = 12, c.layers = 1, c.embed = 6;
  c.text_width = 8, c.text_heads = 2, c.text_ffn = 10, c.text_layers = 2;
  c.word_dim = word_dim, c.freeze_words = freeze, c.max_tokens = 4, c.dropout = dropout;
  return c;
}

// Clips 2 and 3 of a batch of these are false negatives by their words (cosine 5/sqrt(30) = 0.91).
const std::vector<std::string> kCaptions = {"a man walks forward", "someone jumps",
                                            "a person kicks, then jumps", "a person kicks then jumps"};
const std::vector<std::string> kClassTexts = {"walk", "jump", "kick"};

text::Vocabulary micro_vocabulary() { return text::Vocabulary::build(kCaptions, nullptr); }

// A padded batch of up to four clips with multi-label classes.
struct Batch {
  models::MarBatch device;
  ref::MarRefBatch host;
};

Batch make_batch(Recognizer& mar, const std::vector<std::string>& captions,
                 const std::vector<int>& lengths, int frames, uint64_t seed) {
  Batch b;
  const int N = static_cast<int>(lengths.size());
  ref::Vec x = random_vec(int64_t{N} * frames * 66, seed, -2.0, 2.0);
  for (int i = 0; i < N; ++i)
    for (int t = lengths[i]; t < frames; ++t) x.segment((int64_t{i} * frames + t) * 66, 66).setZero();
  b.host.motion = x;
  b.host.lengths = lengths;
  b.host.frames = frames;
  std::ostringstream quiet;
  for (const std::string& c : captions)
    b.host.captions.push_back(mar.vocabulary().encode(c, mar.config().max_tokens, &quiet));
  for (const std::string& c : kClassTexts)
    b.host.class_texts.push_back(mar.vocabulary().encode(c, mar.config().max_tokens, &quiet));
  const std::vector<int> targets = {0, 1, 1, 2};
  const std::vector<std::vector<int>> classes = {{0}, {1}, {2, 1}, {2}};
  b.host.target_class.assign(targets.begin(), targets.begin() + N);
  b.host.classes.assign(classes.begin(), classes.begin() + N);
  b.device.motion = make_tensor(ctx(), {N, frames, 66}, "motion");
  upload(ctx(), b.device.motion, to_floats(x));
  b.device.lengths = lengths;
  b.device.captions = b.host.captions;
  b.device.target_class = b.host.target_class;
  b.device.classes = b.host.classes;
  mar.set_class_texts(kClassTexts);
  return b;
}

// Random parameters for both stores, uploaded; returned by name for the reference.
ref::ParamMap set_random_params(Recognizer& mar, uint64_t seed) {
  ref::ParamMap P = random_named_params(mar.params(), seed);
  const ref::ParamMap frozen = random_named_params(mar.frozen_params(), seed + 1000);
  P.insert(frozen.begin(), frozen.end());
  for (ParamStore* store : {&mar.params(), &mar.frozen_params()})
    if (store->size() > 0) upload(ctx(), store->flat_params(), to_floats(pack_params(*store, P)));
  return P;
}

struct Variant {
  int word_dim;
  bool freeze;
  float dropout;
  bool recognition;
  const char* false_negatives = "words";
  const char* streams = "jbm";
};
std::string describe(const Variant& v) {
  return "word_dim=" + std::to_string(v.word_dim) + " freeze=" + std::to_string(v.freeze) +
         " dropout=" + std::to_string(v.dropout) + " recognition=" + std::to_string(v.recognition) + " false_negatives=" + v.false_negatives +
         " streams=" + v.streams;
}
const Variant kVariants[] = {{0, false, 0.0f, true}, {5, false, 0.2f, true, "text"},
                             {5, true, 0.0f, false}, {0, true, 0.3f, true, "text"},
                             {5, false, 0.2f, true, "words", "j"}};

MarConfig variant_config(const Variant& v) {
  MarConfig c = micro_config(v.word_dim, v.freeze, v.dropout);
  c.false_negatives = v.false_negatives;
  c.streams = v.streams;
  return c;
}

TEST(Recognizer, ReferenceLossGradientsMatchFiniteDifferences) {
  for (const Variant& v : kVariants) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " " + describe(v));
    Recognizer mar(ctx(), variant_config(v), micro_vocabulary(), seed);
    Batch b = make_batch(mar, kCaptions, {5, 3, 2, 4}, 5, seed + 1);
    if (!v.recognition) b.host.target_class.clear();
    const ref::ParamMap P = set_random_params(mar, seed);
    const auto r = ref::recognizer_loss(mar.config(), P, b.host, true, seed, true);
    const ParamStore& store = mar.params();
    expect_gradient_at(
        [&](const ref::Vec& p) {
          return ref::recognizer_loss(mar.config(), unpack_params(store, p, P), b.host, true, seed,
                                      false)
              .total;
        },
        pack_params(store, P), pack_params(store, r.grads), probe_indices(store, 150, 24, seed),
        1e-6, "parameters");
  }
}

TEST(Recognizer, DeviceLossEmbeddingsAndGradientsMatchReference) {
  for (const Variant& v : kVariants) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " " + describe(v));
    Recognizer mar(ctx(), variant_config(v), micro_vocabulary(), seed);
    Batch b = make_batch(mar, kCaptions, {7, 4, 1, 6}, 7, seed + 1);
    if (!v.recognition) b.device.target_class.clear(), b.host.target_class.clear();
    const ref::ParamMap P = set_random_params(mar, seed);
    const ref::Vec grads0 = random_vec(int64_t(mar.params().size()), seed + 2);
    upload(ctx(), mar.params().flat_grads(), to_floats(grads0));

    const models::MarLoss loss = mar.forward(b.device, true, seed + 3);
    mar.backward();
    const auto want = ref::recognizer_loss(mar.config(), P, b.host, true, seed + 3, true);
    EXPECT_NEAR(loss.total, want.total, 1e-4 * (1 + std::abs(want.total)));
    EXPECT_NEAR(loss.recognition, want.recognition, 1e-4 * (1 + std::abs(want.recognition)));
    for (int k = 0; k < models::kMarEmbeddings; ++k)
      EXPECT_NEAR(loss.description[k], want.description[k], 1e-4 * (1 + want.description[k])) << k;
    if (v.recognition) EXPECT_GT(want.recognition, 0.0);
    const ref::Vec g = to_doubles(download(ctx(), mar.params().flat_grads()));
    // Float32 through two towers, cosine similarities and InfoNCE: a looser bound than one layer's.
    expect_grads_match(mar.params(), g - to_doubles(to_floats(grads0)), want.grads, 1e-7);

    // A second forward and backward from the same state is bit-identical.
    upload(ctx(), mar.params().flat_grads(), to_floats(grads0));
    const models::MarLoss again = mar.forward(b.device, true, seed + 3);
    mar.backward();
    EXPECT_EQ(again.total, loss.total);
    EXPECT_TRUE(to_doubles(download(ctx(), mar.params().flat_grads())) == g) << "gradients differ";

    // Inference embeddings (dropout off) against the reference.
    const auto e = mar.encode_motion(b.device.motion, b.device.lengths);
    const auto want_eval = ref::recognizer_loss(mar.config(), P, b.host, false, 0, false);
    for (int k = 0; k < models::kMarEmbeddings; ++k) {
      if (!mar.config().has_embedding(k)) {
        EXPECT_TRUE(e[k].empty()) << "embedding " << k << " of a joint-only model";
        EXPECT_EQ(loss.description[k], 0.0f);
        continue;
      }
      expect_nmse(to_doubles(download(ctx(), e[k])), flat(want_eval.e[k]), 1e-10,
                  "embedding " + std::to_string(k));
    }
    const Tensor t = mar.encode_text(b.host.captions);
    expect_nmse(to_doubles(download(ctx(), t)),
                flat(ref::recognizer_text(mar.config(), P, b.host.captions)), 1e-10, "text embedding");
  }
}

TEST(Recognizer, GuidanceScoreAndInputGradientMatchReferenceAndFiniteDifferences) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  Recognizer mar(ctx(), micro_config(0, false, 0.2f), micro_vocabulary(), seed);
  const int frames = 6;
  const std::vector<int> lengths = {6, 3};
  Batch b = make_batch(mar, {kCaptions[0], kCaptions[1]}, lengths, frames, seed + 1);
  const ref::ParamMap P = set_random_params(mar, seed);
  const ref::Mat c = random_mat(2, mar.config().embed, seed + 2);
  Guarded gc({2, mar.config().embed}, "c"), d_x({2, frames, 66}, "d_x");
  gc.set(c);
  mar.params().zero_grads(ctx());
  for (const auto& weights : {models::GuidanceWeights{}, models::GuidanceWeights::joint_only()}) {
    const std::vector<float> score = mar.guidance(b.device.motion, lengths, gc, weights, d_x);
    const auto want = ref::recognizer_guidance(mar.config(), P, b.host.motion, lengths, frames, c, weights);
    expect_nmse(to_doubles(score), want.score, 1e-10, "S");
    expect_nmse(d_x.get(), want.d_x, 1e-8, "dS/dx");
    // Padding frames do not reach the towers.
    for (int t = lengths[1]; t < frames; ++t)
      EXPECT_EQ(d_x.get().segment((int64_t{frames} + t) * 66, 66).norm(), 0.0) << "frame " << t;
    // S_b depends on x_b only, so d(sum S)/dx stacks the per-sample gradients.
    expect_gradient(
        [&](const ref::Vec& x) {
          return ref::recognizer_guidance(mar.config(), P, x, lengths, frames, c, weights, false)
              .score.sum();
        },
        b.host.motion, want.d_x, 1e-6, "dS/dx (reference)");
  }
  EXPECT_EQ(to_doubles(download(ctx(), mar.params().flat_grads())).norm(), 0.0)
      << "guidance touched parameter gradients";

  // A joint-only model guides with the joint (or fused) embedding; other weights are an error.
  MarConfig joint = micro_config(0, false, 0.0f);
  joint.streams = "j";
  Recognizer j(ctx(), joint, micro_vocabulary(), seed);
  const ref::ParamMap PJ = set_random_params(j, seed + 5);
  const models::GuidanceWeights weights = models::GuidanceWeights::joint_only();
  const std::vector<float> score = j.guidance(b.device.motion, lengths, gc, weights, d_x);
  const auto want = ref::recognizer_guidance(joint, PJ, b.host.motion, lengths, frames, c, weights);
  expect_nmse(to_doubles(score), want.score, 1e-10, "S (joint only)");
  expect_nmse(d_x.get(), want.d_x, 1e-8, "dS/dx (joint only)");
  EXPECT_THROW(j.guidance(b.device.motion, lengths, gc, models::GuidanceWeights{}, d_x), Error);
}

TEST(Recognizer, FalseNegativesAreCaptionsAboveTheThreshold) {
  for (const std::string judge : {"words", "text"}) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " false_negatives=" + judge);
    MarConfig config = micro_config(0, false, 0.0f);
    config.embed = 32;
    config.false_negatives = judge;
    Recognizer mar(ctx(), config, micro_vocabulary(), seed);
    // Clips 0 and 2 are false negatives of each other: their word counts have a cosine of
    // 4 / sqrt(4 * 5) = 0.89; for the text judge the captions are identical.
    const std::vector<std::string> captions = {
        kCaptions[0], kCaptions[1], judge == "words" ? kCaptions[0] + " ." : kCaptions[0]};
    Batch b = make_batch(mar, captions, {5, 4, 3}, 5, seed + 1);
    b.device.target_class.clear();
    set_random_params(mar, seed);
    const models::MarLoss loss = mar.forward(b.device, false, 0);
    const auto e = mar.encode_motion(b.device.motion, b.device.lengths);
    const ref::Mat fused = as_mat(to_doubles(download(ctx(), e[models::kFused])), 3, config.embed);
    const ref::Mat t = as_mat(to_doubles(download(ctx(), mar.encode_text(b.device.captions))), 3,
                              config.embed);
    ref::Mat exclude = ref::Mat::Zero(3, 3);
    if (judge == "words") {
      exclude(0, 2) = exclude(2, 0) = 1;
    } else {
      const ref::Mat tt = ref::cosine_similarity_forward(t, t, 1e-8).out;
      ASSERT_GT(tt(0, 2), 0.999);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) exclude(i, j) = i != j && tt(i, j) > 0.8;
      EXPECT_EQ(exclude(0, 2), 1.0);
      EXPECT_EQ(exclude(2, 0), 1.0);
    }
    const ref::Mat sim = ref::cosine_similarity_forward(fused, t, 1e-8).out;
    const double with = ref::info_nce_forward(sim, exclude, config.temperature);
    const double without = ref::info_nce_forward(sim, ref::Mat(), config.temperature);
    EXPECT_NEAR(loss.description[models::kFused], with, 1e-4 * (1 + with));
    EXPECT_GT(std::abs(with - without), 1e-3) << "removing the false negatives changed nothing";
  }
}

// The gradients point downhill end to end: AdamW on one fixed batch (both towers, both losses)
// drives the loss far below its start.
TEST(Recognizer, AdamWFitsAFixedBatch) {
  MarConfig config = micro_config(0, false, 0.0f);
  config.width = config.text_width = config.embed = 16;
  Recognizer mar(ctx(), config, micro_vocabulary(), 3);
  Batch b = make_batch(mar, kCaptions, {5, 3, 2, 4}, 5, 4);
  b.device.target_class = {0, 1, 2, 2};
  b.device.classes = {{0}, {1}, {2}, {2}};
  train::AdamW opt(ctx(), mar.params(), train::AdamWConfig{});
  const float first = mar.forward(b.device, true, 0).total;
  float last = first;
  for (int step = 0; step < 40; ++step) {
    mar.params().zero_grads(ctx());
    last = mar.forward(b.device, true, 0).total;
    mar.backward();
    opt.step(ctx(), 3e-3f);
  }
  EXPECT_LT(last, 0.4f * first) << "loss " << first << " -> " << last;
}

TEST(Recognizer, PresetParameterCountsMatchModelSpec) {
  // model-spec §5 (paper): per stream Linear(66 -> 512) 34,304, query 512, 8 layers of 2,102,784,
  // LN 1,024, Linear(512 -> 512) 262,656: 17,120,768; x3 = 51,362,304. The spec's 52.55 M adds the
  // released code's unused timestep embedder per stream (Linear(256 -> 512) + Linear(512 -> 512)
  // = 394,240), which coamd does not build.
  const MarConfig paper = MarConfig::preset("paper");
  const auto n = models::mar_parameter_counts(paper, 1000);
  EXPECT_EQ(models::encoder_layer_parameter_count(paper.stream_encoder().layer), 2102784);
  EXPECT_EQ(n.streams, 51362304);
  EXPECT_EQ(n.streams + 3 * 394240, 52545024);
  EXPECT_EQ(n.fusion, 790016);  // 0.79 M
  // Text tower B: 8 layers + LN + Linear = 17,085,952 (the spec's 17.09 M), plus our query token.
  EXPECT_EQ(n.text, 17085952 + 512);
  EXPECT_EQ(n.words, 1000 * 512);
  MarConfig joint = paper;
  joint.streams = "j";
  const auto nj = models::mar_parameter_counts(joint, 1000);
  EXPECT_EQ(nj.streams, 51362304 / 3);
  EXPECT_EQ(nj.fusion, 2 * 512 + 512 * 512 + 512);
  // A built model holds exactly the counted parameters (small preset, GloVe-sized words).
  MarConfig small = MarConfig::preset("small");
  small.word_dim = 100;
  const Recognizer mar(ctx(), small, micro_vocabulary(), 1);
  const auto s = models::mar_parameter_counts(small, mar.vocabulary().size());
  EXPECT_EQ(mar.params().parameter_count(), s.streams + s.fusion + s.text + s.words);
  EXPECT_EQ(s.text, models::pooled_encoder_parameter_count(small.text_encoder()) + 256 * 100 + 256);
}

TEST(Recognizer, ConfigRoundTripsThroughJsonAndPresetsAreChecked) {
  MarConfig c = MarConfig::preset("tiny");
  c.word_dim = 100, c.freeze_words = true, c.recognition_weight = 0.25f, c.streams = "j";
  const MarConfig d = MarConfig::from_json(c.to_json());
  EXPECT_EQ(d.to_json(), c.to_json());
  EXPECT_EQ(d.width, 64);
  EXPECT_TRUE(d.freeze_words);
  EXPECT_THROW(MarConfig::preset("huge"), Error);
  EXPECT_THROW(MarConfig::from_json("{not json"), Error);
  c.streams = "jb";
  EXPECT_THROW(Recognizer(ctx(), c, micro_vocabulary(), 1), Error);
}

TEST(Recognizer, DeterministicBySeed) {
  const MarConfig config = micro_config(5, false, 0.2f);
  Recognizer a(ctx(), config, micro_vocabulary(), 7), b(ctx(), config, micro_vocabulary(), 7),
      other(ctx(), config, micro_vocabulary(), 8);
  const auto pa = download(ctx(), a.params().flat_params());
  EXPECT_TRUE(pa == download(ctx(), b.params().flat_params()));
  EXPECT_FALSE(pa == download(ctx(), other.params().flat_params()));
  Batch batch = make_batch(a, kCaptions, {5, 3, 2, 4}, 5, 11);
  b.set_class_texts(kClassTexts);
  const float la = a.forward(batch.device, true, 3).total;
  EXPECT_EQ(la, b.forward(batch.device, true, 3).total);
  EXPECT_NE(la, a.forward(batch.device, true, 4).total) << "dropout ignores its seed";
}

TEST(Recognizer, GloveRowsInitialiseTheWordTable) {
  const data::Glove glove = data::parse_glove("walks 1 2 3\nzebra 4 5 6\n", "test glove");
  const text::Vocabulary vocabulary = text::Vocabulary::build(kCaptions, &glove);
  ASSERT_NE(vocabulary.id("zebra"), text::Vocabulary::kUnk);
  MarConfig config = micro_config(3, true, 0.0f);
  const Recognizer mar(ctx(), config, vocabulary, 1, &glove);
  const std::vector<float> table = download(ctx(), mar.frozen_params().param("text.words"));
  const int walks = vocabulary.id("walks"), zebra = vocabulary.id("zebra");
  EXPECT_EQ(std::vector<float>(table.begin() + walks * 3, table.begin() + walks * 3 + 3),
            (std::vector<float>{1, 2, 3}));
  EXPECT_EQ(std::vector<float>(table.begin() + zebra * 3, table.begin() + zebra * 3 + 3),
            (std::vector<float>{4, 5, 6}));
  EXPECT_THROW(mar.params().index_of("text.words"), Error);  // frozen: not trainable
  config.word_dim = 4;
  EXPECT_THROW(Recognizer(ctx(), config, vocabulary, 1, &glove), Error);
}

TEST(Recognizer, RejectsBadInput) {
  Recognizer mar(ctx(), micro_config(0, false, 0.0f), micro_vocabulary(), 1);
  Batch b = make_batch(mar, kCaptions, {5, 3, 2, 4}, 5, 1);
  models::MarBatch bad = b.device;
  bad.lengths = {5, 0, 2, 4};
  EXPECT_THROW(mar.forward(bad, false, 0), Error);
  bad = b.device;
  bad.captions[1].clear();
  EXPECT_THROW(mar.forward(bad, false, 0), Error);
  bad = b.device;
  bad.target_class = {0, 1, 9, 0};
  EXPECT_THROW(mar.forward(bad, false, 0), Error);
  bad = b.device;
  bad.captions.pop_back();
  EXPECT_THROW(mar.forward(bad, false, 0), Error);
  EXPECT_THROW(mar.backward(), Error);  // no successful forward since
  EXPECT_THROW(mar.encode_words(" ,  "), Error) << "a caption of punctuation only has words";
  EXPECT_THROW(mar.encode_words(""), Error);
  const Tensor x = make_tensor(ctx(), {1, 5, 60}, "x");
  EXPECT_THROW(mar.encode_motion(x, {5}), Error);
}

}  // namespace
}  // namespace coamd::test
