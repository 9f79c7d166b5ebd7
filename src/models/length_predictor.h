// The length predictor (model-spec §3.3, MARDM's length estimator): text embedding -> MLP with
// LayerNorm, LeakyReLU 0.2 and dropout -> logits over length classes, trained with cross-entropy.
// Class k is a motion of k latent tokens (4 k frames), so generation without a given length can
// draw a plausible one. Layers: for each hidden width h_i: Linear, LN (affine, eps 1e-5),
// LeakyReLU(0.2), Dropout (every hidden layer but the last); then Linear(h_last -> classes).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "runtime/context.h"

namespace coamd::models {

struct LengthPredictorConfig {
  int input = 512;  // the text embedding's size
  std::vector<int> hidden = {512, 256, 128};
  int classes = 50;  // token lengths 0 .. 49 (196 frames = 49 tokens)
  float dropout = 0.2f;
  float slope = 0.2f;
  float eps = 1e-5f;
  std::string to_json() const;
  static LengthPredictorConfig from_json(const std::string& json);  // Status::format_error
  void check() const;
};

class LengthPredictor {
 public:
  // PyTorch's Linear init (weights and biases U(+-1/sqrt(fan_in))), LN weight 1 and bias 0;
  // deterministic in seed.
  LengthPredictor(Context& ctx, const LengthPredictorConfig& config, uint64_t seed);
  ~LengthPredictor();
  LengthPredictor(const LengthPredictor&) = delete;
  LengthPredictor& operator=(const LengthPredictor&) = delete;

  const LengthPredictorConfig& config() const { return config_; }
  ParamStore& params() { return params_; }
  const ParamStore& params() const { return params_; }

  // text [B, input] on the host, targets [B] classes (token lengths; outside [0, classes) ignores
  // the sample). The mean cross-entropy stays on the device in loss(). Dropout when train, from
  // Philox stream `seed`; with `first`, the batch is a shard from sample `first` of a whole batch
  // and draws that batch's dropout masks of its samples (data-parallel training: equal shards'
  // mean losses average to the whole batch's when every target is valid).
  void forward(const std::vector<float>& text, const std::vector<int>& targets, bool train,
               uint64_t seed, int first = 0);
  Tensor loss() const;
  float read_loss() const;  // synchronises
  // Gradients of the last forward's loss, accumulated (+=) into params().grads.
  void backward();
  // Softmax probabilities [B, classes] of the evaluation-mode network (host, row-major).
  std::vector<float> probabilities(const std::vector<float>& text);
  // One class per sample drawn from those probabilities by inverse CDF on Philox stream `seed`.
  std::vector<int> sample(const std::vector<float>& text, uint64_t seed);

  struct Impl;

 private:
  void run(const std::vector<float>& text, bool train, uint64_t seed, int first);
  Context& ctx_;
  LengthPredictorConfig config_;
  ParamStore params_;
  std::unique_ptr<Impl> impl_;
};

// The class drawn for uniform u in [0, 1) from probabilities p (inverse CDF; the last class
// takes what rounding leaves).
int sample_class(const float* p, int classes, float u);

}  // namespace coamd::models
