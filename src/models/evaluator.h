// The text-motion evaluator of the evaluation suite (issue 12; model-spec 6.1, the T2M
// evaluator's architecture), independent of the recognizer that guides generation. Two towers
// into one embedding space:
//   motion [B, T, 66] -> movement encoder: Conv1d(66 -> M, k4 s2 p1), Dropout, LeakyReLU,
//            Conv1d(M -> M, k4 s2 p1), Dropout, LeakyReLU, per-step Linear(M -> M)  (T/4 steps)
//        -> BiGRU head over frames / 4 steps (hidden H_m)
//   text: word vectors [B, L, 300] + Linear(15 -> 300)(POS one-hots [B, L, 15])
//        -> BiGRU head over the caption's tokens (hidden H_t)
//   BiGRU head (width H): Linear(in -> H), GRU forwards and reversed (packed: each starts from a
//   learned initial state, the reverse one at the last valid step; ops/gru.h), their final states
//   concatenated [B, 2H] -> Linear(2H -> H), LayerNorm, LeakyReLU -> Linear(H -> E).
// Parameter names follow the T2M modules' state dicts ("<tower>.input_emb.weight",
// "<tower>.gru.weight_ih_l0_reverse", "<tower>.hidden" [2, H], "<tower>.output_net.0.weight", ...;
// "movement.main.0.weight" is a convolution in ops/conv1d.h's [C_out, K, C_in] layout, where
// PyTorch's is [C_out, C_in, K]). Initialisation as T2M: Xavier-normal weights and zero biases for
// the convolutions and linears, PyTorch's U(+-1/sqrt(H)) for the GRUs, N(0, 1) initial states.
// Training (the contrastive objective) is not part of this file.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "runtime/context.h"

namespace coamd::models {

struct EvaluatorConfig {
  int motion_dim = 66;
  int movement = 512;        // M: the movement encoder's channels
  int motion_hidden = 1024;  // H_m
  int word = 300, pos = 15;  // word-vector size, POS classes
  int text_hidden = 512;     // H_t
  int embedding = 512;       // E
  float dropout = 0.2f;      // the movement encoder's
  float slope = 0.2f;        // LeakyReLU
  float eps = 1e-5f;         // LayerNorm
  static constexpr int kUnitLength = 4;  // frames per movement step (two stride-2 convolutions)
  void check() const;
  // tiny (every width 64: tests, the procedural data), small (256) or paper (the widths above).
  static EvaluatorConfig preset(const std::string& name);
  std::string to_json() const;
  static EvaluatorConfig from_json(const std::string& json);  // missing keys keep their defaults
};

class Evaluator {
 public:
  Evaluator(Context& ctx, const EvaluatorConfig& config, uint64_t seed);
  ~Evaluator();
  Evaluator(const Evaluator&) = delete;
  Evaluator& operator=(const Evaluator&) = delete;

  const EvaluatorConfig& config() const { return config_; }
  ParamStore& params() { return params_; }
  const ParamStore& params() const { return params_; }

  // motion: [B, frames, motion_dim] row-major (normalised features, zero-padded), frames a
  // positive multiple of kUnitLength; lengths[b] in [1, frames] valid frames, of which the BiGRU
  // sees lengths[b] / kUnitLength steps (T2M's m_lens // unit_length). Dropout when train, from
  // Philox stream `seed`. Returns the embeddings [B, E] (device; valid until the next call).
  const Tensor& encode_motion(const std::vector<float>& motion, int frames,
                              const std::vector<int>& lengths, bool train, uint64_t seed);
  // Gradient of the last encode_motion's embeddings [B, E]: parameter gradients accumulate.
  void backward_motion(const Tensor& d_embedding);

  // words [B, tokens, word] and pos [B, tokens, pos] row-major; lengths[b] in [1, tokens].
  const Tensor& encode_text(const std::vector<float>& words, const std::vector<float>& pos,
                            int tokens, const std::vector<int>& lengths);
  void backward_text(const Tensor& d_embedding);

  struct Tower;

 private:
  Context& ctx_;
  EvaluatorConfig config_;
  ParamStore params_;
  std::unique_ptr<Tower> motion_, text_;
};

}  // namespace coamd::models
