// CoAMD's Multi-modal Action Recognizer (MAR; paper §3.1 / §3.3, model-spec §5) with the text
// encoder that stands in for CLIP.
//
// Motion tower: per stream s in (joint, bone, motion) of the normalised motion x [B, T, 66]
// (streams as ops::streams_forward), e_s = PooledEncoder_s(Linear(66 -> W)(stream_s)) [B, E];
// fused e_f = Linear(3E -> E)(LN(concat(e_j, e_b, e_m))).
// Text tower ("B"): words -> embedding table [V, D] (learned, or GloVe-initialised; frozen or
// fine-tuned) -> Linear(D -> W) when D != W -> PooledEncoder (the learned [CLS]-style query token
// is the pooled token) -> [N, E]. Key padding from frame / token lengths in both.
// The paper's text tower takes CLIP's EOT position over all 77 tokens without a mask; ours is
// trained from scratch, so it pools a query token over the real tokens only.
//
// Loss of a batch of N clips with one caption each (eq. 1, both towers trained):
//   L = sum_k w_k InfoNCE_tau(cos(e_k, t), excl) + lambda * InfoNCE_tau_r(cos(e_f, l), excl_r)
// with t the caption embeddings, w = (1, 1/3, 1/3, 1/3) for (f, j, b, m), excl(i, j) the false
// negatives: captions j whose similarity to caption i exceeds 0.8, l_i the embedding of the text of one class c_i of
// clip i, and excl_r(i, j) = [c_j is a class of clip i] (multi-label: any class of the clip is a
// positive, so it is no negative). The paper judges caption similarity with frozen CLIP; here
// false_negatives = "words" (the default) uses a judge that is frozen too, the cosine of the
// captions' word-count vectors (the same words in nearly the same numbers), and "text" the
// cosine of the (detached) text embeddings being trained. At initialisation the text embeddings
// of unrelated captions have cosines of 0.78 to 0.98 (tiny, small and paper presets, measured),
// so "text" would remove every negative until the tower has learnt. The released code trains only the recognition term and leaves
// the text tower untrained (model-spec §5); following the paper, both are trained here.
//
// Guidance (§5.1, eq. 6): S_b = sum_k w_k cos(e_k(x_b), c_b) and dS/dx through the motion tower
// only (no parameter gradient).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "data/glove.h"
#include "models/pooled_encoder.h"
#include "runtime/context.h"
#include "text/vocabulary.h"

namespace coamd::models {

struct MarConfig {
  // Motion streams.
  int width = 512, heads = 8, ffn = 1024, layers = 8;
  int embed = 512;  // E: the shared embedding size
  float dropout = 0.2f;
  int joints = 22;
  std::string skeleton = "smpl22";  // the bone pairs (data::skeleton_by_name)
  // "jbm": the three streams; "j": the joint stream alone (paper table 3's "J only"), fused by
  // LN(E) -> Linear(E -> E). The bone and motion embeddings are then absent (empty tensors,
  // zero loss terms) and guidance must give them weight 0.
  std::string streams = "jbm";
  // Text tower.
  int text_width = 512, text_heads = 8, text_ffn = 1024, text_layers = 8;
  int word_dim = 0;  // D; 0: = text_width (no input linear). GloVe needs its own dimension here
  bool freeze_words = false;  // frozen: the table is in frozen_params(), not in params()
  int max_tokens = 32;        // longer captions are truncated with a warning
  // Losses.
  float temperature = 0.1f;              // description InfoNCE (eq. 1)
  float recognition_temperature = 0.1f;  // recognition InfoNCE against the class texts
  float recognition_weight = 0.5f;       // lambda
  float false_negative_threshold = 0.8f;
  std::string false_negatives = "words";  // "words" or "text", see above

  int dims() const { return joints * 3; }
  int num_streams() const { return streams == "j" ? 1 : 3; }
  bool has_embedding(int k) const { return k == 0 || k <= num_streams(); }  // MarEmbedding k
  PooledEncoderConfig stream_encoder() const;
  PooledEncoderConfig text_encoder() const;
  int words_dim() const { return word_dim > 0 ? word_dim : text_width; }
  // "tiny" (W 64, 2 layers), "small" (W 256, 4 layers), "paper" (W 512, 8 layers, 8 heads, FFN
  // 1024, E 512); Status::invalid_argument otherwise.
  static MarConfig preset(const std::string& name);
  std::string to_json() const;
  static MarConfig from_json(const std::string& json);  // missing keys keep their defaults
};

// The two towers' parameter counts by part (embedding table excluded from `text`).
struct MarParameterCounts {
  int64_t streams = 0;   // the stream encoders with their input linears
  int64_t fusion = 0;    // LN(SE) + Linear(SE -> E) for S streams
  int64_t text = 0;      // text encoder after the word table (input linear included)
  int64_t words = 0;     // the word table V x D
};
MarParameterCounts mar_parameter_counts(const MarConfig& config, int vocabulary_size);

// Stream order of the embeddings everywhere: fused, joint, bone, motion.
enum MarEmbedding { kFused = 0, kJoint = 1, kBone = 2, kMotion = 3 };
constexpr int kMarEmbeddings = 4;

struct GuidanceWeights {
  std::array<float, kMarEmbeddings> w{0.7f, 0.1f, 0.1f, 0.1f};  // paper §3.3
  static GuidanceWeights joint_only() { return {{0.0f, 1.0f, 0.0f, 0.0f}}; }
};

// One training batch. motion: [N, T, 66] normalised, zero on padding frames; lengths[i] in
// [1, T]. captions[i]: token ids of clip i's caption (Vocabulary::encode). target_class[i]: one
// class of clip i (its label text is the recognition positive) and classes[i] all of them; both
// empty skips the recognition term.
struct MarBatch {
  Tensor motion;
  std::vector<int> lengths;
  std::vector<std::vector<int32_t>> captions;
  std::vector<int> target_class;
  std::vector<std::vector<int>> classes;
};

// A shard of a global training batch (data-parallel training, train/replicas.h). The MarBatch then
// holds the captions, target_class and classes of the whole batch but the motion and lengths of its
// samples [first, first + lengths.size()) only. The replica embeds its own clips and their texts,
// `gather` hands every replica's embeddings to all, and the losses are the whole batch's (every
// negative and false negative of the global batch). backward() propagates only this shard's rows
// of the embedding gradients, times `replicas`: the loop's mean of the replicas' gradients is then
// their sum, the whole batch's gradient.
struct MarShard {
  int first = 0;
  int replicas = 1;
  // Stacks every replica's mine[k] in rank order into whole[k], on every replica (train::gather_rows).
  std::function<void(const std::vector<Tensor>& mine, const std::vector<Tensor>& whole)> gather;
};

struct MarLoss {
  float total = 0, recognition = 0;
  std::array<float, kMarEmbeddings> description{};  // per embedding, before the weights
};

class Recognizer {
 public:
  // Declares and initialises every parameter, deterministic in `seed`: Linear layers as PyTorch
  // (U(+-1/sqrt(fan_in))), in_proj Xavier-uniform with zero biases as nn.MultiheadAttention, LNs
  // (1, 0), query tokens and word rows N(0, 1); with `glove` (dimension = words_dim()) the rows of
  // words it has are copied from it.
  Recognizer(Context& ctx, const MarConfig& config, text::Vocabulary vocabulary, uint64_t seed,
             const data::Glove* glove = nullptr);
  ~Recognizer();
  Recognizer(const Recognizer&) = delete;
  Recognizer& operator=(const Recognizer&) = delete;

  const MarConfig& config() const { return config_; }
  const text::Vocabulary& vocabulary() const { return vocabulary_; }
  ParamStore& params() { return params_; }  // everything trainable
  const ParamStore& params() const { return params_; }
  // The word table when config.freeze_words (else an empty store): saved with the checkpoint,
  // never optimised.
  ParamStore& frozen_params() { return frozen_; }
  const ParamStore& frozen_params() const { return frozen_; }

  // The texts of the action classes (index = class id) that MarBatch::target_class names.
  void set_class_texts(const std::vector<std::string>& texts);
  int num_classes() const { return static_cast<int>(class_ids_.size()); }
  // Token ids of a text (truncated to config.max_tokens with a warning on stderr).
  std::vector<int32_t> encode_words(const std::string& text) const;

  // Losses of the batch, on the device: loss_terms() holds total, recognition and the four
  // description terms (each [1]) until the next forward. No loss is read back; the one blocking
  // read is ops::embedding_forward's check of the token ids.
  // With a shard, the batch is that shard of a global batch (MarShard).
  void forward_enqueue(const MarBatch& batch, bool train, uint64_t dropout_seed, const MarShard* shard = nullptr);
  // forward_enqueue and a read of the terms.
  MarLoss forward(const MarBatch& batch, bool train, uint64_t dropout_seed);
  std::array<Tensor, 2 + kMarEmbeddings> loss_terms() const;
  // Gradients of the total loss, accumulated (+=) into params(); after a forward of the same
  // batch (its tensors still alive).
  void backward();

  // Inference. x [B, T, 66] -> the four embeddings [B, E] (arena views valid until the next pass).
  std::array<Tensor, kMarEmbeddings> encode_motion(const Tensor& x, const std::vector<int>& lengths);
  // Texts -> [N, E] (arena view valid until the next text pass).
  Tensor encode_text(const std::vector<std::vector<int32_t>>& token_ids);

  // The guidance score S [B] of x [B, T, 66] (true lengths) against text embeddings c [B, E], and
  // dS_b/dx_b written into d_x [B, T, 66] (zero on padding frames). No parameter gradient is
  // touched; dropout is off.
  std::vector<float> guidance(const Tensor& x, const std::vector<int>& lengths, const Tensor& c,
                              const GuidanceWeights& weights, const Tensor& d_x);

  struct Impl;

 private:
  std::array<Tensor, kMarEmbeddings> motion_forward(const Tensor& x, const std::vector<int>& lengths,
                                                    bool train, uint64_t seed);
  // d_e: the gradients of the four embeddings; d_x (empty: not needed) gets the input gradient.
  void motion_backward(const std::array<Tensor, kMarEmbeddings>& d_e, bool param_grads,
                       const Tensor& d_x);
  Tensor text_forward(const std::vector<std::vector<int32_t>>& token_ids, bool train,
                      uint64_t seed);
  void text_backward(const Tensor& d_text);

  Context& ctx_;
  MarConfig config_;
  text::Vocabulary vocabulary_;
  ParamStore params_, frozen_;
  std::vector<std::vector<int32_t>> class_ids_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace coamd::models
