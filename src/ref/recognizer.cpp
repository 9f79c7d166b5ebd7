#include "ref/recognizer.h"

#include <algorithm>
#include <string>

#include "data/skeleton.h"
#include "ref/cosine_similarity.h"
#include "ref/dropout.h"
#include "ref/embedding.h"
#include "ref/info_nce.h"
#include "ref/layernorm.h"
#include "ref/linear.h"
#include "ref/sinusoidal.h"
#include "ref/streams.h"

namespace coamd::ref {
namespace {

using models::kMarEmbeddings;
using models::MarConfig;
using models::PooledEncoderConfig;

constexpr int kStreams = 3;
const char* const kStreamNames[kStreams] = {"joint.", "bone.", "motion."};
constexpr double kDescriptionWeights[kMarEmbeddings] = {1.0, 1.0 / 3, 1.0 / 3, 1.0 / 3};
constexpr double kCosineEps = 1e-8;
constexpr double kLayerNormEps = 1e-5;

std::string layer_prefix(const std::string& prefix, int i) {
  return prefix + "layer" + std::to_string(i) + ".";
}

Mat dropout_rows(const Mat& in, double p, uint64_t seed, int site) {
  if (p == 0.0) return in;
  return cols_of(dropout_forward(flat_of(in), static_cast<float>(p), seed,
                                 models::encoder_layer_dropout_offset(site)),
                 in.cols());
}

// models::PooledEncoder: input rows [B*L, W] -> [B, E].
struct Pooled {
  PooledEncoderConfig config;
  const ParamMap& P;
  std::string prefix;
  std::vector<int> keys;  // lengths + 1
  bool train;
  uint64_t seed;
  int first_site;
  int B = 0, L = 0;
  std::vector<Mat> inputs;
  std::vector<EncoderLayerForward> layers;
  Mat pooled, normed;
  Vec mean, rstd;

  double p() const { return train ? config.layer.dropout : 0.0; }
  int layer_site(int i) const { return first_site + 1 + i * models::kEncoderLayerDropoutSites; }

  Mat forward(const Mat& emb, const std::vector<int>& lengths) {
    B = static_cast<int>(lengths.size());
    L = static_cast<int>(emb.rows() / B);
    const int64_t W = config.width();
    keys.clear();
    for (int n : lengths) keys.push_back(n + 1);
    const Mat pe = sinusoidal_positions(L + 1, W);
    const Vec query = P.at(prefix + "query");
    Mat h(int64_t{B} * (L + 1), W);
    for (int b = 0; b < B; ++b) {
      h.row(int64_t{b} * (L + 1)) = query.transpose();
      h.middleRows(int64_t{b} * (L + 1) + 1, L) = emb.middleRows(int64_t{b} * L, L);
      h.middleRows(int64_t{b} * (L + 1), L + 1) += pe;
    }
    h = dropout_rows(h, p(), seed, first_site);
    inputs.clear();
    layers.clear();
    for (int i = 0; i < config.layers; ++i) {
      inputs.push_back(h);
      layers.push_back(encoder_layer_forward(config.layer, P, layer_prefix(prefix, i), h, keys,
                                             train, seed, layer_site(i)));
      h = layers.back().out;
    }
    pooled = Mat(B, W);
    for (int b = 0; b < B; ++b) pooled.row(b) = h.row(int64_t{b} * (L + 1));
    auto n = layernorm_forward(pooled, P.at(prefix + "norm.weight"), P.at(prefix + "norm.bias"),
                               config.layer.eps);
    normed = n.out, mean = n.mean, rstd = n.rstd;
    return linear_forward(normed, named_matrix(P, prefix + "proj.weight", W), P.at(prefix + "proj.bias"));
  }

  // d_out [B, E] -> d_emb [B*L, W]; gradients into G when G is not null.
  Mat backward(const Mat& d_out, ParamMap* G) {
    const int64_t W = config.width();
    const auto lp = linear_backward(d_out, normed, named_matrix(P, prefix + "proj.weight", W));
    const auto ln = layernorm_backward(lp.d_in, pooled, mean, rstd, P.at(prefix + "norm.weight"));
    ParamMap scratch;
    ParamMap& g = G ? *G : scratch;
    add_grad(g, prefix + "proj.weight", flat_of(lp.d_weight));
    add_grad(g, prefix + "proj.bias", lp.d_bias);
    add_grad(g, prefix + "norm.weight", ln.d_weight);
    add_grad(g, prefix + "norm.bias", ln.d_bias);
    Mat d_h = Mat::Zero(int64_t{B} * (L + 1), W);
    for (int b = 0; b < B; ++b) d_h.row(int64_t{b} * (L + 1)) = ln.d_in.row(b);
    for (int i = config.layers - 1; i >= 0; --i)
      d_h = encoder_layer_backward(config.layer, P, layer_prefix(prefix, i), d_h, layers[i],
                                   inputs[i], keys, train, seed, layer_site(i), g);
    d_h = dropout_rows(d_h, p(), seed, first_site);
    Mat d_emb(int64_t{B} * L, W);
    Vec d_query = Vec::Zero(W);
    for (int b = 0; b < B; ++b) {
      d_query += d_h.row(int64_t{b} * (L + 1)).transpose();
      d_emb.middleRows(int64_t{b} * L, L) = d_h.middleRows(int64_t{b} * (L + 1) + 1, L);
    }
    add_grad(g, prefix + "query", d_query);
    return d_emb;
  }
};

int stream_first_site(const MarConfig& c, int s) {
  return s * models::pooled_encoder_dropout_sites(c.stream_encoder());
}

// The motion tower with its saved state.
struct MotionTower {
  const MarConfig& c;
  const ParamMap& P;
  bool train;
  uint64_t seed;
  int B = 0, T = 0;
  std::vector<int> lengths, bone_ref;
  std::vector<Mat> stream_in;  // [B*T, 66] each
  std::vector<Pooled> towers;
  Mat cat, normed;
  Vec mean, rstd;

  int64_t x_size() const { return int64_t{B} * T * c.dims(); }

  std::array<Mat, kMarEmbeddings> forward(const Vec& x, const std::vector<int>& len, int frames) {
    lengths = len, B = static_cast<int>(len.size()), T = frames;
    const auto& sk = data::skeleton_by_name(c.skeleton);
    bone_ref.assign(sk.bone_ref.begin(), sk.bone_ref.end());
    const auto st = streams_forward(x, lengths, bone_ref, B, T);
    const int64_t F = c.dims(), E = c.embed, S = c.num_streams();
    stream_in = {cols_of(x, F), cols_of(st.bone, F), cols_of(st.motion, F)};
    std::array<Mat, kMarEmbeddings> e;
    cat = Mat(B, S * E);
    towers.clear();
    const PooledEncoderConfig pc = c.stream_encoder();
    for (int s = 0; s < S; ++s)
      towers.push_back(Pooled{pc, P, kStreamNames[s], {}, train, seed, stream_first_site(c, s)});
    for (int s = 0; s < S; ++s) {
      const std::string p = kStreamNames[s];
      const Mat emb = linear_forward(stream_in[s], named_matrix(P, p + "input.weight", F),
                                     P.at(p + "input.bias"));
      e[1 + s] = towers[s].forward(emb, lengths);
      cat.middleCols(s * E, E) = e[1 + s];
    }
    auto n = layernorm_forward(cat, P.at("fusion.norm.weight"), P.at("fusion.norm.bias"),
                               kLayerNormEps);
    normed = n.out, mean = n.mean, rstd = n.rstd;
    e[0] = linear_forward(normed, named_matrix(P, "fusion.proj.weight", S * E),
                          P.at("fusion.proj.bias"));
    return e;
  }

  // Returns d_x (flat [B, T, 66]); parameter gradients into G when not null.
  Vec backward(const std::array<Mat, kMarEmbeddings>& d_e, ParamMap* G) {
    const int64_t F = c.dims(), E = c.embed, S = c.num_streams();
    ParamMap scratch;
    ParamMap& g = G ? *G : scratch;
    const auto lf = linear_backward(d_e[0], normed, named_matrix(P, "fusion.proj.weight", S * E));
    const auto nf = layernorm_backward(lf.d_in, cat, mean, rstd, P.at("fusion.norm.weight"));
    add_grad(g, "fusion.proj.weight", flat_of(lf.d_weight));
    add_grad(g, "fusion.proj.bias", lf.d_bias);
    add_grad(g, "fusion.norm.weight", nf.d_weight);
    add_grad(g, "fusion.norm.bias", nf.d_bias);
    std::vector<Vec> d_in(kStreams, Vec::Zero(x_size()));
    for (int s = 0; s < S; ++s) {
      const std::string p = kStreamNames[s];
      const Mat d_emb = towers[s].backward(nf.d_in.middleCols(s * E, E) + d_e[1 + s], &g);
      const auto li = linear_backward(d_emb, stream_in[s], named_matrix(P, p + "input.weight", F));
      add_grad(g, p + "input.weight", flat_of(li.d_weight));
      add_grad(g, p + "input.bias", li.d_bias);
      d_in[s] = flat_of(li.d_in);
    }
    return d_in[0] + streams_backward(d_in[1], d_in[2], lengths, bone_ref, B, T);
  }
};

// The text tower with its saved state.
struct TextTower {
  const MarConfig& c;
  const ParamMap& P;
  bool train;
  uint64_t seed;
  std::vector<int32_t> ids;
  Mat words;
  Pooled tower;

  TextTower(const MarConfig& c, const ParamMap& P, bool train, uint64_t seed,
            const PooledEncoderConfig& pc)
      : c(c), P(P), train(train), seed(seed),
        tower{pc, P, "text.", {}, train, seed,
              stream_first_site(c, kStreams)} {}

  bool projected() const { return c.words_dim() != c.text_width; }

  Mat forward(const std::vector<std::vector<int32_t>>& texts) {
    const int L = c.max_tokens;
    ids.assign(texts.size() * L, text::Vocabulary::kPad);
    std::vector<int> lengths;
    for (size_t i = 0; i < texts.size(); ++i) {
      std::copy(texts[i].begin(), texts[i].end(), ids.begin() + int64_t(i) * L);
      lengths.push_back(static_cast<int>(texts[i].size()));
    }
    words = embedding_forward(named_matrix(P, "text.words", c.words_dim()), ids);
    const Mat emb = projected() ? linear_forward(words, named_matrix(P, "text.input.weight", c.words_dim()),
                                                 P.at("text.input.bias"))
                                : words;
    return tower.forward(emb, lengths);
  }

  void backward(const Mat& d_out, ParamMap& g) {
    Mat d = tower.backward(d_out, &g);
    if (projected()) {
      const auto li = linear_backward(d, words, named_matrix(P, "text.input.weight", c.words_dim()));
      add_grad(g, "text.input.weight", flat_of(li.d_weight));
      add_grad(g, "text.input.bias", li.d_bias);
      d = li.d_in;
    }
    if (!c.freeze_words) {
      const Mat zero = Mat::Zero(P.at("text.words").size() / c.words_dim(), c.words_dim());
      add_grad(g, "text.words", flat_of(embedding_backward(zero, d, ids)));
    }
  }
};

}  // namespace

MarRefResult recognizer_loss(const MarConfig& c, const ParamMap& P, const MarRefBatch& batch,
                             bool train, uint64_t seed, bool with_grads) {
  const int N = static_cast<int>(batch.lengths.size());
  const bool recognition = !batch.target_class.empty();
  std::vector<std::vector<int32_t>> texts = batch.captions;
  Mat exclude_class = Mat::Zero(N, N);
  if (recognition) {
    for (int i = 0; i < N; ++i) texts.push_back(batch.class_texts[batch.target_class[i]]);
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j)
        for (int k : batch.classes[i])
          if (k == batch.target_class[j]) exclude_class(i, j) = 1.0;
  }
  MotionTower motion{c, P, train, seed};
  TextTower text(c, P, train, seed, c.text_encoder());
  MarRefResult r;
  r.e = motion.forward(batch.motion, batch.lengths, batch.frames);
  r.t = text.forward(texts);
  const Mat captions = r.t.topRows(N);
  Mat tt;
  if (c.false_negatives == "text") {
    tt = cosine_similarity_forward(captions, captions, kCosineEps).out;
  } else {
    // Word-count vectors of the captions.
    int32_t words = 0;
    for (const auto& ids : batch.captions)
      for (int32_t id : ids) words = std::max(words, id + 1);
    Mat counts = Mat::Zero(N, words);
    for (int i = 0; i < N; ++i)
      for (int32_t id : batch.captions[i]) counts(i, id) += 1;
    tt = cosine_similarity_forward(counts, counts, kCosineEps).out;
  }
  const Mat exclude = (tt.array() > double(c.false_negative_threshold)).cast<double>().matrix();
  std::array<CosineSimilarityForward, kMarEmbeddings> sims;
  for (int k = 0; k < kMarEmbeddings; ++k) {
    if (!c.has_embedding(k)) continue;
    sims[k] = cosine_similarity_forward(r.e[k], captions, kCosineEps);
    r.description[k] = info_nce_forward(sims[k].out, exclude, c.temperature);
    r.total += kDescriptionWeights[k] * r.description[k];
  }
  CosineSimilarityForward rec;
  if (recognition) {
    rec = cosine_similarity_forward(r.e[0], r.t.bottomRows(N), kCosineEps);
    r.recognition = info_nce_forward(rec.out, exclude_class, c.recognition_temperature);
    r.total += c.recognition_weight * r.recognition;
  }
  if (!with_grads) return r;
  std::array<Mat, kMarEmbeddings> d_e;
  Mat d_t = Mat::Zero(r.t.rows(), r.t.cols());
  for (int k = 0; k < kMarEmbeddings; ++k) {
    if (!c.has_embedding(k)) continue;
    const Mat d_sim = info_nce_backward(sims[k].out, exclude, c.temperature, kDescriptionWeights[k]);
    const auto b = cosine_similarity_backward(d_sim, sims[k].a_normalized, sims[k].b_normalized,
                                              sims[k].a_norm, sims[k].b_norm);
    d_e[k] = b.d_a;
    d_t.topRows(N) += b.d_b;
  }
  if (recognition) {
    const Mat d_sim = info_nce_backward(rec.out, exclude_class, c.recognition_temperature,
                                        c.recognition_weight);
    const auto b = cosine_similarity_backward(d_sim, rec.a_normalized, rec.b_normalized,
                                              rec.a_norm, rec.b_norm);
    d_e[0] += b.d_a;
    d_t.bottomRows(N) += b.d_b;
  }
  motion.backward(d_e, &r.grads);
  text.backward(d_t, r.grads);
  return r;
}

Mat recognizer_text(const MarConfig& c, const ParamMap& P,
                    const std::vector<std::vector<int32_t>>& token_ids) {
  TextTower text(c, P, false, 0, c.text_encoder());
  return text.forward(token_ids);
}

MarRefGuidance recognizer_guidance(const MarConfig& c, const ParamMap& P, const Vec& x,
                                   const std::vector<int>& lengths, int frames, const Mat& cond,
                                   const models::GuidanceWeights& weights, bool with_grad) {
  MotionTower motion{c, P, false, 0};
  const auto e = motion.forward(x, lengths, frames);
  const int B = static_cast<int>(lengths.size());
  MarRefGuidance g;
  g.score = Vec::Zero(B);
  std::array<Mat, kMarEmbeddings> d_e;
  for (int k = 0; k < kMarEmbeddings; ++k) {
    if (!c.has_embedding(k)) continue;
    const auto s = cosine_similarity_forward(e[k], cond, kCosineEps);
    g.score += weights.w[k] * s.out.diagonal();
    const Mat d_sim = Mat(static_cast<double>(weights.w[k]) * Mat::Identity(B, B));
    d_e[k] = cosine_similarity_backward(d_sim, s.a_normalized, s.b_normalized, s.a_norm, s.b_norm).d_a;
  }
  if (with_grad) g.d_x = motion.backward(d_e, nullptr);
  return g;
}

}  // namespace coamd::ref
