#include "models/recognizer.h"

#include <cmath>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>

#include "data/skeleton.h"
#include "io/json_fields.h"
#include "models/slots.h"
#include "ops/activation.h"
#include "ops/concat.h"
#include "ops/cosine_similarity.h"
#include "ops/elementwise.h"
#include "ops/embedding.h"
#include "ops/info_nce.h"
#include "ops/layernorm.h"
#include "ops/linear.h"
#include "ops/streams.h"

namespace coamd::models {
namespace {

constexpr int kStreams = 3;
const char* const kStreamNames[kStreams] = {"joint.", "bone.", "motion."};
// Description-loss weights of (fused, joint, bone, motion): the fused term plus the streams'
// average (model-spec §5's commented-out variant).
constexpr float kDescriptionWeights[kMarEmbeddings] = {1.0f, 1.0f / 3, 1.0f / 3, 1.0f / 3};
constexpr float kCosineEps = 1e-8f;
constexpr float kLayerNormEps = 1e-5f;  // PyTorch's default

// Seven loss slots: total, recognition, then the four description terms.
constexpr int kLossTerms = 2 + kMarEmbeddings;

}  // namespace

PooledEncoderConfig MarConfig::stream_encoder() const {
  return {{width, heads, ffn, dropout, kLayerNormEps}, layers, embed};
}

PooledEncoderConfig MarConfig::text_encoder() const {
  return {{text_width, text_heads, text_ffn, dropout, kLayerNormEps}, text_layers, embed};
}

MarConfig MarConfig::preset(const std::string& name) {
  MarConfig c;
  if (name == "tiny") {
    c.width = c.text_width = c.embed = 64;
    c.ffn = c.text_ffn = 128;
    c.heads = c.text_heads = 4;
    c.layers = c.text_layers = 2;
  } else if (name == "small") {
    c.width = c.text_width = c.embed = 256;
    c.ffn = c.text_ffn = 512;
    c.heads = c.text_heads = 8;
    c.layers = c.text_layers = 4;
  } else if (name != "paper") {
    fail(Status::invalid_argument, "recognizer: unknown preset '" + name + "' (tiny, small, paper)");
  }
  return c;
}

std::string MarConfig::to_json() const {
  return nlohmann::json{{"width", width},
                        {"heads", heads},
                        {"ffn", ffn},
                        {"layers", layers},
                        {"embed", embed},
                        {"dropout", dropout},
                        {"joints", joints},
                        {"skeleton", skeleton},
                        {"streams", streams},
                        {"text_width", text_width},
                        {"text_heads", text_heads},
                        {"text_ffn", text_ffn},
                        {"text_layers", text_layers},
                        {"word_dim", word_dim},
                        {"freeze_words", freeze_words},
                        {"max_tokens", max_tokens},
                        {"temperature", temperature},
                        {"recognition_temperature", recognition_temperature},
                        {"recognition_weight", recognition_weight},
                        {"false_negative_threshold", false_negative_threshold},
                        {"false_negatives", false_negatives}}
      .dump();
}

MarConfig MarConfig::from_json(const std::string& text) {
  MarConfig c;
  try {
    const std::string what = "recognizer config";
    const auto j = nlohmann::json::parse(text);
    c.width = io::json_field(j, "width", c.width, what);
    c.heads = io::json_field(j, "heads", c.heads, what);
    c.ffn = io::json_field(j, "ffn", c.ffn, what);
    c.layers = io::json_field(j, "layers", c.layers, what);
    c.embed = io::json_field(j, "embed", c.embed, what);
    c.dropout = io::json_field(j, "dropout", c.dropout, what);
    c.joints = io::json_field(j, "joints", c.joints, what);
    c.skeleton = io::json_field(j, "skeleton", c.skeleton, what);
    c.streams = io::json_field(j, "streams", c.streams, what);
    c.text_width = io::json_field(j, "text_width", c.text_width, what);
    c.text_heads = io::json_field(j, "text_heads", c.text_heads, what);
    c.text_ffn = io::json_field(j, "text_ffn", c.text_ffn, what);
    c.text_layers = io::json_field(j, "text_layers", c.text_layers, what);
    c.word_dim = io::json_field(j, "word_dim", c.word_dim, what);
    c.freeze_words = io::json_field(j, "freeze_words", c.freeze_words, what);
    c.max_tokens = io::json_field(j, "max_tokens", c.max_tokens, what);
    c.temperature = io::json_field(j, "temperature", c.temperature, what);
    c.recognition_temperature = io::json_field(j, "recognition_temperature", c.recognition_temperature, what);
    c.recognition_weight = io::json_field(j, "recognition_weight", c.recognition_weight, what);
    c.false_negative_threshold = io::json_field(j, "false_negative_threshold", c.false_negative_threshold, what);
    c.false_negatives = io::json_field(j, "false_negatives", c.false_negatives, what);
  } catch (const nlohmann::json::exception& e) {
    fail(Status::format_error, std::string("recognizer config JSON: ") + e.what());
  }
  return c;
}

MarParameterCounts mar_parameter_counts(const MarConfig& c, int vocabulary_size) {
  MarParameterCounts n;
  const int64_t W = c.width, E = c.embed, D = c.words_dim(), Wt = c.text_width;
  const int64_t S = c.num_streams();
  n.streams = S * (W * c.dims() + W + pooled_encoder_parameter_count(c.stream_encoder()));
  n.fusion = 2 * S * E + E * S * E + E;
  n.text = pooled_encoder_parameter_count(c.text_encoder()) + (D != Wt ? Wt * D + Wt : 0);
  n.words = int64_t{vocabulary_size} * D;
  return n;
}

// The motion side's and the losses' tensors; the encoders own their activations.
struct Recognizer::Impl {
  std::array<std::unique_ptr<PooledEncoder>, kStreams> streams;
  std::unique_ptr<PooledEncoder> text;
  Tensor bone_ref;

  // Motion tensors for batch x frames.
  struct Motion {
    Tensor bone, motion, lengths, cat, normed, mean, rstd, fused, d_normed, d_cat, d_bone,
        d_motion, d_streams;
    // Stream s's feature gradient [B, E].
    Tensor d_stream(int s) const { return d_streams.slice(s * fused.dim(0), fused.dim(0)); }
  };
  static std::vector<Slot<Motion>> motion_slots(int64_t B, int64_t T, int64_t F, int64_t E,
                                                int64_t streams) {
    using S = Motion;
    const Shape frames{B, T, F}, row{B, E}, cat{B, streams * E};
    return {{&S::bone, "bone", frames},      {&S::motion, "motion", frames},
            {&S::lengths, "lengths", {B}, DType::i32},
            {&S::cat, "concat", cat},        {&S::normed, "fusion norm", cat},
            {&S::mean, "fusion mean", {B}},  {&S::rstd, "fusion rstd", {B}},
            {&S::fused, "fused", row},       {&S::d_normed, "d_fusion norm", cat},
            {&S::d_cat, "d_concat", cat},    {&S::d_bone, "d_bone", frames},
            {&S::d_motion, "d_motion", frames},
            {&S::d_streams, "d_streams", {streams * B, E}}};
  }
  std::unique_ptr<Arena> motion_arena;
  Motion m;
  int batch = 0, frames = 0;
  Tensor x;  // the last motion forward's input
  StagedUpload<int32_t> upload_lengths;

  // Text tensors for rows x max_tokens.
  std::unique_ptr<Arena> text_arena;
  Tensor ids, words, d_words;
  int text_rows = 0;
  std::vector<int32_t> ids_host;
  StagedUpload<int32_t> upload_ids;

  // One cosine-similarity matrix of the losses / guidance with what its backward reads.
  struct Similarity {
    Tensor sim, a_normalized, b_normalized, a_norm, b_norm, d_sim, d_a, d_b;
  };
  // Loss tensors for N clips: similarity 0..3 description, 4 recognition, 5 caption-caption.
  static constexpr int kSims = kMarEmbeddings + 2;
  std::unique_ptr<Arena> loss_arena;
  std::array<Similarity, kSims> sims;
  Tensor exclude, exclude_class, d_text, d_fused_extra;
  std::array<Tensor, kLossTerms> terms;
  std::array<Tensor, kMarEmbeddings> d_e;
  int loss_rows = 0;
  // A shard's (MarShard): its rows (0 without a shard), the whole batch's gathered embeddings
  // [N, E] and texts' [2N, E], and its own texts' gradient [2 own, E].
  int loss_own_rows = 0;
  std::array<Tensor, kMarEmbeddings> gathered_e;
  Tensor gathered_t, d_own_text;
  StagedUpload<float> upload_exclude, upload_exclude_class;
  // Guidance similarities for B samples against their texts.
  std::unique_ptr<Arena> guidance_arena;
  std::array<Similarity, kMarEmbeddings> guidance_sims;
  int guidance_rows = 0;
  // The last forward's state, for backward().
  bool has_forward = false, recognition = false, train = false;
  uint64_t seed = 0;
  int shard_first = 0;     // the batch's first clip in the whole batch
  float grad_scale = 1.0f;  // a shard's: its replica count (the replicas' gradients sum)
  std::array<Tensor, kMarEmbeddings> e;
  Tensor t;  // text embeddings of the captions and (recognition) the class texts
};

Recognizer::Recognizer(Context& ctx, const MarConfig& config, text::Vocabulary vocabulary,
                       uint64_t seed, const data::Glove* glove)
    : ctx_(ctx), config_(config), vocabulary_(std::move(vocabulary)), impl_(std::make_unique<Impl>()) {
  require(config.embed > 0 && config.max_tokens > 0 && config.temperature > 0 &&
              config.recognition_temperature > 0,
          "recognizer: embed, max_tokens and the temperatures must be positive");
  require(config.false_negatives == "words" || config.false_negatives == "text",
          "recognizer: false_negatives '" + config.false_negatives + "' is not words or text");
  require(config.streams == "jbm" || config.streams == "j",
          "recognizer: streams '" + config.streams + "' is not jbm or j");
  const data::Skeleton& skeleton = data::skeleton_by_name(config.skeleton);
  require(skeleton.num_joints() == config.joints,
          "recognizer: skeleton '" + config.skeleton + "' has " +
              std::to_string(skeleton.num_joints()) + " joints, the config " +
              std::to_string(config.joints));
  const int64_t W = config.width, E = config.embed, D = config.words_dim(), Wt = config.text_width;
  const int64_t S = config.num_streams();
  for (int s = 0; s < S; ++s) {
    const std::string p = kStreamNames[s];
    params_.add(p + "input.weight", {W, config.dims()});
    params_.add(p + "input.bias", {W});
    pooled_encoder_declare(params_, p, config.stream_encoder());
  }
  params_.add("fusion.norm.weight", {S * E});
  params_.add("fusion.norm.bias", {S * E});
  params_.add("fusion.proj.weight", {E, S * E});
  params_.add("fusion.proj.bias", {E});
  (config.freeze_words ? frozen_ : params_).add("text.words", {vocabulary_.size(), D});
  if (D != Wt) {
    params_.add("text.input.weight", {Wt, D});
    params_.add("text.input.bias", {Wt});
  }
  pooled_encoder_declare(params_, "text.", config.text_encoder());
  params_.allocate(ctx);
  frozen_.allocate(ctx);

  require(!glove || glove->dim == D, "recognizer: word vectors of dimension " +
                                         std::to_string(glove ? glove->dim : 0) +
                                         " for word_dim " + std::to_string(D));
  std::mt19937_64 rng(seed);
  const auto ends_with = [](const std::string& s, const std::string& tail) {
    return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
  };
  for (ParamStore* store : {&params_, &frozen_}) {
    for (const auto& e : store->entries()) {
      std::vector<float> v(static_cast<size_t>(shape_numel(e.shape)));
      const std::string& n = e.name;
      const bool norm = n.find("norm") != std::string::npos;
      if (ends_with(n, "query") || n == "text.words") {
        std::normal_distribution<float> normal(0.0f, 1.0f);
        for (float& x : v) x = normal(rng);
        if (n == "text.words" && glove)
          for (int32_t id = 0; id < vocabulary_.size(); ++id)
            if (const float* g = glove->find(vocabulary_.word(id)))
              std::copy(g, g + D, v.begin() + int64_t{id} * D);
      } else if (norm) {
        std::fill(v.begin(), v.end(), ends_with(n, ".weight") ? 1.0f : 0.0f);
      } else if (ends_with(n, "in_proj.weight")) {
        const float bound = std::sqrt(6.0f / static_cast<float>(e.shape[0] + e.shape[1]));
        std::uniform_real_distribution<float> dist(-bound, bound);
        for (float& x : v) x = dist(rng);
      } else if (ends_with(n, "in_proj.bias") || ends_with(n, "out_proj.bias")) {
        std::fill(v.begin(), v.end(), 0.0f);
      } else {
        // A Linear's weight [out, in] or bias [out]: PyTorch's U(+-1/sqrt(in)) for both.
        const std::string weight = ends_with(n, ".bias") ? n.substr(0, n.size() - 4) + "weight" : n;
        const int64_t fan_in = store->entries()[store->index_of(weight)].shape[1];
        const float bound = 1.0f / std::sqrt(static_cast<float>(fan_in));
        std::uniform_real_distribution<float> dist(-bound, bound);
        for (float& x : v) x = dist(rng);
      }
      upload(ctx, store->param(store->index_of(n)), v);
    }
    store->zero_grads(ctx);
  }
  Impl& m = *impl_;
  for (int s = 0; s < S; ++s)
    m.streams[s] = std::make_unique<PooledEncoder>(ctx, config.stream_encoder(), params_,
                                                   kStreamNames[s]);
  m.text = std::make_unique<PooledEncoder>(ctx, config.text_encoder(), params_, "text.");
  m.bone_ref = make_tensor(ctx, {config.joints}, "recognizer bone_ref", DType::i32);
  upload(ctx, m.bone_ref, std::vector<int32_t>(skeleton.bone_ref.begin(), skeleton.bone_ref.end()));
}

Recognizer::~Recognizer() = default;

void Recognizer::set_class_texts(const std::vector<std::string>& texts) {
  std::vector<std::vector<int32_t>> ids;
  for (const std::string& t : texts) ids.push_back(encode_words(t));
  class_ids_ = std::move(ids);
}

std::vector<int32_t> Recognizer::encode_words(const std::string& text) const {
  return vocabulary_.encode(text, config_.max_tokens, &std::cerr);
}

namespace {

// Dropout sites: the three streams, then the text encoder.
int stream_first_site(const MarConfig& c, int s) {
  return s * pooled_encoder_dropout_sites(c.stream_encoder());
}
int text_first_site(const MarConfig& c) { return stream_first_site(c, kStreams); }

}  // namespace

std::array<Tensor, kMarEmbeddings> Recognizer::motion_forward(const Tensor& x,
                                                              const std::vector<int>& lengths,
                                                              bool train, uint64_t seed) {
  require(x.rank() == 3 && x.dim(2) == config_.dims(),
          "recognizer: motion '" + x.name + "' " + shape_string(x.shape) +
              " must be [batch, frames, " + std::to_string(config_.dims()) + "]");
  const int B = static_cast<int>(x.dim(0)), T = static_cast<int>(x.dim(1));
  require(static_cast<int>(lengths.size()) == B, "recognizer: " + std::to_string(lengths.size()) +
                                                     " lengths for a batch of " + std::to_string(B));
  for (int len : lengths)
    require(len >= 1 && len <= T, "recognizer: motion length " + std::to_string(len) +
                                      " outside [1, " + std::to_string(T) + "]");
  Impl& m = *impl_;
  if (B != m.batch || T != m.frames) {
    const auto slots = Impl::motion_slots(B, T, config_.dims(), config_.embed, config_.num_streams());
    m.motion_arena.reset();
    m.motion_arena = std::make_unique<Arena>(ctx_, slots_size(slots), "recognizer motion");
    m.m = slots_alloc(*m.motion_arena, slots, "recognizer");
    m.batch = B, m.frames = T;
  }
  const int S = config_.num_streams();
  for (int s = 0; s < S; ++s) m.streams[s]->prepare(B, T);
  m.x = x;
  m.upload_lengths(ctx_, m.m.lengths, std::vector<int32_t>(lengths.begin(), lengths.end()));
  if (S > 1) ops::streams_forward(ctx_, m.m.bone, m.m.motion, x, m.m.lengths, m.bone_ref);
  const Tensor inputs[kStreams] = {x, m.m.bone, m.m.motion};
  std::vector<Tensor> features;
  std::array<Tensor, kMarEmbeddings> e;
  for (int s = 0; s < S; ++s) {
    const std::string p = kStreamNames[s];
    ops::linear_forward(ctx_, m.streams[s]->input(), inputs[s], params_.param(p + "input.weight"),
                        params_.param(p + "input.bias"));
    e[1 + s] = m.streams[s]->forward(lengths, train, seed, stream_first_site(config_, s));
    features.push_back(e[1 + s]);
  }
  ops::concat_forward(ctx_, m.m.cat, features);
  ops::layernorm_forward(ctx_, m.m.normed, m.m.mean, m.m.rstd, m.m.cat,
                         params_.param("fusion.norm.weight"), params_.param("fusion.norm.bias"),
                         kLayerNormEps);
  ops::linear_forward(ctx_, m.m.fused, m.m.normed, params_.param("fusion.proj.weight"),
                      params_.param("fusion.proj.bias"));
  e[kFused] = m.m.fused;
  return e;
}

void Recognizer::motion_backward(const std::array<Tensor, kMarEmbeddings>& d_e, bool param_grads,
                                 const Tensor& d_x) {
  Impl& m = *impl_;
  const auto grad = [&](const std::string& name) {
    return param_grads ? params_.grad(name) : Tensor();
  };
  ops::linear_backward(ctx_, m.m.d_normed, grad("fusion.proj.weight"), grad("fusion.proj.bias"),
                       d_e[kFused], m.m.normed, params_.param("fusion.proj.weight"));
  ops::layernorm_backward(ctx_, m.m.d_cat, grad("fusion.norm.weight"), grad("fusion.norm.bias"),
                          m.m.d_normed, m.m.cat, m.m.mean, m.m.rstd,
                          params_.param("fusion.norm.weight"));
  const int S = config_.num_streams();
  std::vector<Tensor> d_streams;
  for (int s = 0; s < S; ++s) d_streams.push_back(m.m.d_stream(s));
  ops::concat_backward(ctx_, d_streams, m.m.d_cat);
  const Tensor inputs[kStreams] = {m.x, m.m.bone, m.m.motion};
  // The joint stream is x itself: its input gradient goes straight into d_x.
  const Tensor d_inputs[kStreams] = {d_x, m.m.d_bone, m.m.d_motion};
  for (int s = 0; s < S; ++s) {
    const std::string p = kStreamNames[s];
    const Tensor d_stream = m.m.d_stream(s);
    ops::axpy(ctx_, d_stream, d_e[1 + s], 1.0f);
    const Tensor& d_emb = m.streams[s]->backward(d_stream, param_grads);
    ops::linear_backward(ctx_, d_x.empty() ? Tensor() : d_inputs[s], grad(p + "input.weight"),
                         grad(p + "input.bias"), d_emb, inputs[s], params_.param(p + "input.weight"));
  }
  if (!d_x.empty() && S > 1)
    ops::streams_backward(ctx_, d_x, m.m.d_bone, m.m.d_motion, m.m.lengths, m.bone_ref);
}

Tensor Recognizer::text_forward(const std::vector<std::vector<int32_t>>& token_ids, bool train,
                                uint64_t seed) {
  const int N = static_cast<int>(token_ids.size()), L = config_.max_tokens;
  require(N > 0, "recognizer: no texts to encode");
  Impl& m = *impl_;
  const int64_t D = config_.words_dim(), Wt = config_.text_width;
  const bool projected = D != Wt;
  if (N != m.text_rows) {
    m.text_arena.reset();
    const int64_t n = int64_t{N} * L;
    m.text_arena = std::make_unique<Arena>(
        ctx_, arena_aligned(n) + (projected ? 2 * arena_aligned(n * D) : 0), "recognizer text");
    m.ids = m.text_arena->alloc({n}, "recognizer token ids", DType::i32);
    if (projected) {
      m.words = m.text_arena->alloc({n, D}, "recognizer words");
      m.d_words = m.text_arena->alloc({n, D}, "recognizer d_words");
    }
    m.text_rows = N;
  }
  m.text->prepare(N, L);
  std::vector<int> lengths(N);
  m.ids_host.assign(static_cast<size_t>(N) * L, text::Vocabulary::kPad);
  for (int i = 0; i < N; ++i) {
    const auto& ids = token_ids[i];
    require(!ids.empty() && static_cast<int>(ids.size()) <= L,
            "recognizer: text " + std::to_string(i) + " has " + std::to_string(ids.size()) +
                " tokens (1 to " + std::to_string(L) + " expected)");
    std::copy(ids.begin(), ids.end(), m.ids_host.begin() + int64_t{i} * L);
    lengths[i] = static_cast<int>(ids.size());
  }
  m.upload_ids(ctx_, m.ids, m.ids_host);
  const Tensor table = (config_.freeze_words ? frozen_ : params_).param("text.words");
  const Tensor input = m.text->input().reshaped({int64_t{N} * L, Wt});
  if (projected) {
    ops::embedding_forward(ctx_, m.words, table, m.ids);
    ops::linear_forward(ctx_, input, m.words, params_.param("text.input.weight"),
                        params_.param("text.input.bias"));
  } else {
    ops::embedding_forward(ctx_, input, table, m.ids);
  }
  return m.text->forward(lengths, train, seed, text_first_site(config_));
}

void Recognizer::text_backward(const Tensor& d_text) {
  Impl& m = *impl_;
  const Tensor& d_input = m.text->backward(d_text, true);
  const int64_t n = int64_t{m.text_rows} * config_.max_tokens;
  const Tensor d_in = d_input.reshaped({n, config_.text_width});
  const bool projected = config_.words_dim() != config_.text_width;
  if (projected)
    ops::linear_backward(ctx_, config_.freeze_words ? Tensor() : m.d_words,
                         params_.grad("text.input.weight"), params_.grad("text.input.bias"), d_in,
                         m.words, params_.param("text.input.weight"));
  if (!config_.freeze_words)
    ops::embedding_backward(ctx_, params_.grad("text.words"), projected ? m.d_words : d_in, m.ids);
}

std::array<Tensor, kMarEmbeddings> Recognizer::encode_motion(const Tensor& x,
                                                             const std::vector<int>& lengths) {
  impl_->has_forward = false;
  return motion_forward(x, lengths, false, 0);
}

Tensor Recognizer::encode_text(const std::vector<std::vector<int32_t>>& token_ids) {
  impl_->has_forward = false;
  return text_forward(token_ids, false, 0);
}

namespace {

// Sizes one similarity of N x M rows of E.
std::vector<Slot<Recognizer::Impl::Similarity>> similarity_slots(int64_t N, int64_t M, int64_t E) {
  using S = Recognizer::Impl::Similarity;
  return {{&S::sim, "similarity", {N, M}},   {&S::a_normalized, "a normalized", {N, E}},
          {&S::b_normalized, "b normalized", {M, E}}, {&S::a_norm, "a norm", {N}},
          {&S::b_norm, "b norm", {M}},       {&S::d_sim, "d_similarity", {N, M}},
          {&S::d_a, "d_a", {N, E}},          {&S::d_b, "d_b", {M, E}}};
}

void similarity_forward(Context& ctx, const Recognizer::Impl::Similarity& s, const Tensor& a,
                        const Tensor& b) {
  ops::cosine_similarity_forward(ctx, s.sim, s.a_normalized, s.b_normalized, s.a_norm, s.b_norm,
                                 a, b, kCosineEps);
}

// d_a and d_b from s.d_sim.
void similarity_backward(Context& ctx, const Recognizer::Impl::Similarity& s) {
  ops::cosine_similarity_backward(ctx, s.d_a, s.d_b, s.d_sim, s.a_normalized, s.b_normalized,
                                  s.a_norm, s.b_norm);
}

// excl(i, j) = 1 where i != j and the word-count vectors of captions i and j have a cosine above
// the threshold.
std::vector<float> word_false_negatives(const std::vector<std::vector<int32_t>>& captions,
                                        float threshold) {
  const size_t N = captions.size();
  std::vector<std::map<int32_t, double>> counts(N);
  std::vector<double> norms(N);
  for (size_t i = 0; i < N; ++i) {
    for (int32_t id : captions[i]) counts[i][id] += 1;
    for (const auto& [id, n] : counts[i]) norms[i] += n * n;
    norms[i] = std::sqrt(norms[i]);
  }
  std::vector<float> exclude(N * N, 0.0f);
  for (size_t i = 0; i < N; ++i)
    for (size_t j = 0; j < N; ++j) {
      if (i == j) continue;
      double dot = 0;
      for (const auto& [id, n] : counts[i]) {
        const auto it = counts[j].find(id);
        if (it != counts[j].end()) dot += n * it->second;
      }
      exclude[i * N + j] = dot > threshold * norms[i] * norms[j] ? 1.0f : 0.0f;
    }
  return exclude;
}

}  // namespace

void Recognizer::forward_enqueue(const MarBatch& batch, bool train, uint64_t dropout_seed, const MarShard* shard) {
  Impl& m = *impl_;
  m.has_forward = false;
  const int N = static_cast<int>(batch.captions.size());   // the whole batch
  const int own = static_cast<int>(batch.lengths.size());  // its clips embedded here
  const int first = shard ? shard->first : 0;
  require(N >= 1 && (shard ? own >= 1 && first >= 0 && first + own <= N && shard->replicas >= 1 &&
                                 own * shard->replicas == N && shard->gather
                           : own == N),
          "recognizer: a batch needs one caption per clip (" + std::to_string(N) + " captions, " + std::to_string(own) +
              " clips" + (shard ? " from clip " + std::to_string(first) + " of a shard, with a gather" : std::string()) +
              ")");
  const bool recognition = !batch.target_class.empty();
  require(!recognition || (static_cast<int>(batch.target_class.size()) == N &&
                           static_cast<int>(batch.classes.size()) == N),
          "recognizer: target_class and classes need one entry per clip");
  // The texts embedded here: this shard's captions, then (recognition) its clips' class texts.
  std::vector<std::vector<int32_t>> texts(batch.captions.begin() + first, batch.captions.begin() + first + own);
  std::vector<float> exclude_class;
  if (recognition) {
    exclude_class.assign(static_cast<size_t>(N) * N, 0.0f);
    for (int i = 0; i < N; ++i) {
      const int c = batch.target_class[i];
      require(c >= 0 && c < num_classes(),
              "recognizer: class " + std::to_string(c) + " of clip " + std::to_string(i) +
                  " has no text (" + std::to_string(num_classes()) + " classes set)");
    }
    for (int i = first; i < first + own; ++i) texts.push_back(class_ids_[batch.target_class[i]]);
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j)
        for (int c : batch.classes[i])
          if (c == batch.target_class[j]) exclude_class[size_t(i) * N + j] = 1.0f;
  }
  const int64_t E = config_.embed;
  const int own_rows = shard ? own : 0;  // the shard's rows, 0 without a shard
  if (N != m.loss_rows || own_rows != m.loss_own_rows) {
    std::vector<Slot<Impl::Similarity>> one = similarity_slots(N, N, E);
    size_t total = Impl::kSims * slots_size(one) + 2 * arena_aligned(int64_t{N} * N) +
                   arena_aligned(2 * int64_t{N} * E) + arena_aligned(int64_t{N} * E) +
                   kLossTerms * arena_aligned(1);
    if (shard)
      total += kMarEmbeddings * arena_aligned(int64_t{N} * E) + arena_aligned(2 * int64_t{N} * E) +
               arena_aligned(2 * int64_t{own} * E);
    m.loss_arena.reset();
    m.loss_arena = std::make_unique<Arena>(ctx_, total, "recognizer losses");
    for (auto& s : m.sims) s = slots_alloc(*m.loss_arena, one, "recognizer");
    m.exclude = m.loss_arena->alloc({N, N}, "recognizer false negatives");
    m.exclude_class = m.loss_arena->alloc({N, N}, "recognizer class positives");
    m.d_text = m.loss_arena->alloc({2 * int64_t{N}, E}, "recognizer d_text");
    m.d_fused_extra = m.loss_arena->alloc({N, E}, "recognizer d_fused");
    for (auto& t : m.terms) t = m.loss_arena->alloc({1}, "recognizer loss");
    if (shard) {
      for (auto& g : m.gathered_e) g = m.loss_arena->alloc({N, E}, "recognizer gathered embeddings");
      m.gathered_t = m.loss_arena->alloc({2 * int64_t{N}, E}, "recognizer gathered text embeddings");
      m.d_own_text = m.loss_arena->alloc({2 * int64_t{own}, E}, "recognizer d_text of the shard");
    }
    m.loss_rows = N;
    m.loss_own_rows = own_rows;
  }
  m.e = motion_forward(batch.motion, batch.lengths, train, dropout_seed);
  m.t = text_forward(texts, train, dropout_seed);
  m.recognition = recognition, m.train = train, m.seed = dropout_seed;
  m.shard_first = first;
  m.grad_scale = shard ? static_cast<float>(shard->replicas) : 1.0f;
  // What the losses compare: this batch's embeddings, or the whole batch's gathered from every shard.
  std::array<Tensor, kMarEmbeddings> e = m.e;
  Tensor t = m.t;
  if (shard) {  // every shard's embeddings, then its captions' and class texts', in rank order
    std::vector<Tensor> mine, whole;
    for (int k = 0; k < kMarEmbeddings; ++k)
      if (config_.has_embedding(k)) {
        mine.push_back(m.e[k]);
        whole.push_back(e[k] = m.gathered_e[k]);
      }
    for (int part = 0; part < (recognition ? 2 : 1); ++part) {
      mine.push_back(m.t.slice(part * own, own));
      whole.push_back(m.gathered_t.slice(part * N, N));
    }
    shard->gather(mine, whole);
    t = m.gathered_t.slice(0, recognition ? 2 * N : N);
  }
  const Tensor captions = t.slice(0, N);
  if (config_.false_negatives == "words") {
    m.upload_exclude(ctx_, m.exclude,
                     word_false_negatives(batch.captions, config_.false_negative_threshold));
  } else {
    // Captions whose (detached) embedding is within the threshold of another's:
    // exclude = relu(cos - threshold) is nonzero exactly where cos > threshold.
    const Impl::Similarity& tt = m.sims[Impl::kSims - 1];
    similarity_forward(ctx_, tt, captions, captions);
    fill(ctx_, m.exclude, -config_.false_negative_threshold);
    ops::axpy(ctx_, m.exclude, tt.sim, 1.0f);
    ops::activation_forward(ctx_, ops::Activation::relu, m.exclude, m.exclude);
  }
  Tensor& total = m.terms[0];
  fill(ctx_, total, 0.0f);
  for (int k = 0; k < kMarEmbeddings; ++k) {
    if (!config_.has_embedding(k)) {
      fill(ctx_, m.terms[2 + k], 0.0f);
      continue;
    }
    similarity_forward(ctx_, m.sims[k], e[k], captions);
    ops::info_nce_forward(ctx_, m.terms[2 + k], m.sims[k].sim, m.exclude, config_.temperature);
    ops::axpy(ctx_, total, m.terms[2 + k], kDescriptionWeights[k]);
  }
  fill(ctx_, m.terms[1], 0.0f);
  if (recognition) {
    m.upload_exclude_class(ctx_, m.exclude_class, exclude_class);
    const Impl::Similarity& r = m.sims[kMarEmbeddings];
    similarity_forward(ctx_, r, e[kFused], t.slice(N, N));
    ops::info_nce_forward(ctx_, m.terms[1], r.sim, m.exclude_class,
                          config_.recognition_temperature);
    ops::axpy(ctx_, total, m.terms[1], config_.recognition_weight);
  }
  m.has_forward = true;
}

MarLoss Recognizer::forward(const MarBatch& batch, bool train, uint64_t dropout_seed) {
  forward_enqueue(batch, train, dropout_seed);
  MarLoss loss;
  loss.total = download(ctx_, impl_->terms[0])[0];
  loss.recognition = download(ctx_, impl_->terms[1])[0];
  for (int k = 0; k < kMarEmbeddings; ++k)
    loss.description[k] = download(ctx_, impl_->terms[2 + k])[0];
  return loss;
}

std::array<Tensor, 2 + kMarEmbeddings> Recognizer::loss_terms() const { return impl_->terms; }

void Recognizer::backward() {
  Impl& m = *impl_;
  require(m.has_forward, "recognizer: backward() needs a forward() of the batch first");
  const int N = m.loss_rows;
  const bool sharded = m.loss_own_rows > 0;
  // The rows of this batch's own clips and texts in the whole batch's gradients.
  const int first = m.shard_first, own = sharded ? m.loss_own_rows : N;
  const Tensor d_captions = m.d_text.slice(0, N);
  std::array<Tensor, kMarEmbeddings> d_e;
  for (int k = 0; k < kMarEmbeddings; ++k) {
    if (!config_.has_embedding(k)) continue;
    const Impl::Similarity& s = m.sims[k];
    ops::info_nce_backward(ctx_, s.d_sim, s.sim, m.exclude, config_.temperature,
                           kDescriptionWeights[k] * m.grad_scale);
    similarity_backward(ctx_, s);
    if (k == 0)
      copy(ctx_, d_captions, s.d_b);
    else
      ops::axpy(ctx_, d_captions, s.d_b, 1.0f);
    d_e[k] = s.d_a.slice(first, own);
  }
  Tensor d_text = d_captions;
  if (m.recognition) {
    const Impl::Similarity& r = m.sims[kMarEmbeddings];
    ops::info_nce_backward(ctx_, r.d_sim, r.sim, m.exclude_class, config_.recognition_temperature,
                           config_.recognition_weight * m.grad_scale);
    ops::cosine_similarity_backward(ctx_, m.d_fused_extra, m.d_text.slice(N, N), r.d_sim,
                                    r.a_normalized, r.b_normalized, r.a_norm, r.b_norm);
    ops::axpy(ctx_, d_e[kFused], m.d_fused_extra.slice(first, own), 1.0f);
    d_text = m.d_text;
  }
  if (sharded) {  // this shard's caption rows, then its class-text rows, as text_forward embedded them
    copy(ctx_, m.d_own_text.slice(0, own), d_captions.slice(first, own));
    if (m.recognition) copy(ctx_, m.d_own_text.slice(own, own), m.d_text.slice(N + first, own));
    d_text = m.d_own_text.slice(0, m.recognition ? 2 * own : own);
  }
  motion_backward(d_e, true, Tensor());
  text_backward(d_text);
}

std::vector<float> Recognizer::guidance(const Tensor& x, const std::vector<int>& lengths,
                                        const Tensor& c, const GuidanceWeights& weights,
                                        const Tensor& d_x) {
  Impl& m = *impl_;
  m.has_forward = false;
  const int B = static_cast<int>(x.dim(0));
  require_shape(c, {B, config_.embed}, "recognizer guidance (text embeddings)");
  require_shape(d_x, x.shape, "recognizer guidance (d_x)");
  for (int k = 0; k < kMarEmbeddings; ++k)
    require(config_.has_embedding(k) || weights.w[k] == 0.0f,
            "recognizer guidance: weight " + std::to_string(weights.w[k]) + " for embedding " +
                std::to_string(k) + ", which a '" + config_.streams + "' model lacks");
  const auto e = motion_forward(x, lengths, false, 0);
  // Guidance pairs sample b with text b: the diagonal of each B x B similarity, whose gradient
  // is w_k on the diagonal.
  const int64_t E = config_.embed;
  if (B != m.guidance_rows) {
    m.guidance_arena.reset();
    m.guidance_arena = std::make_unique<Arena>(
        ctx_, kMarEmbeddings * slots_size(similarity_slots(B, B, E)), "recognizer guidance");
    for (auto& s : m.guidance_sims)
      s = slots_alloc(*m.guidance_arena, similarity_slots(B, B, E), "recognizer guidance");
    m.guidance_rows = B;
  }
  std::array<Tensor, kMarEmbeddings> d_e;
  for (int k = 0; k < kMarEmbeddings; ++k) {
    if (!config_.has_embedding(k)) continue;
    const Impl::Similarity& s = m.guidance_sims[k];
    similarity_forward(ctx_, s, e[k], c);
    std::vector<float> diagonal(size_t(B) * B, 0.0f);
    for (int b = 0; b < B; ++b) diagonal[size_t(b) * B + b] = weights.w[k];
    upload(ctx_, s.d_sim, diagonal);
    similarity_backward(ctx_, s);
    d_e[k] = s.d_a;
  }
  motion_backward(d_e, false, d_x);
  std::vector<float> score(B, 0.0f);
  for (int k = 0; k < kMarEmbeddings; ++k) {
    if (!config_.has_embedding(k)) continue;
    const std::vector<float> sim = download(ctx_, m.guidance_sims[k].sim);
    for (int b = 0; b < B; ++b) score[b] += weights.w[k] * sim[size_t(b) * B + b];
  }
  return score;
}

}  // namespace coamd::models
