// The generator of CoAMD (paper §3.2, model-spec §3-4): the masked autoregressive transformer and
// the flow-matching head, with the training objective and the building blocks of sampling.
//
// Flow matching, in the spec's (SiT's) notation, with the paper's eq. 4-5 beside it:
//   x0 ~ N(0, I) noise, x1 the clean latent token, t ~ U(0, 1)
//   x_t = t x1 + (1 - t) x0        paper: z_{m,t'} = (1 - t') z_{m,0} + t' eps, with t' = 1 - t,
//                                         z_{m,0} = x1 (data), eps = x0 (noise)
//   u   = x1 - x0                  paper: the velocity eps - z_{m,0} = -u (time runs the other way)
//   loss = mean over the loss tokens of mean_c (v_theta(x_t, t, z) - u)^2      (paper eq. 5)
// Sampling integrates dx/dt = v from t = 0 (noise) to t = 1 (data), i.e. the paper's eq. 12 from
// t' = 1 to 0. The loss tokens are the masked ones, each repeated `multiplier` times with its own
// t and noise (the diffusion batch multiplier); the head runs on those rows only.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "models/flow_head.h"
#include "models/masked_transformer.h"
#include "runtime/context.h"

namespace coamd::models {

struct GeneratorConfig {
  MaskedTransformerConfig transformer;
  FlowHeadConfig head;  // head.channels = transformer.channels, head.condition = transformer.width
  int multiplier = 4;          // diffusion batch multiplier
  float cfg_drop = 0.1f;       // per-sample probability of zeroing the text embedding in training
  float corrupt_noise = 0.1f;  // share of the masked tokens whose input is N(0, I) noise
  float corrupt_mask = 0.88f;  // of the others, the share that become the mask token; the rest
                               // keep their true latent (both as in the released code)

  // "tiny" (D 64, transformer 2 x 128, head 3 x 128, text 64), "small" (D 256, 4 x 384,
  // 6 x 512, text 256), "paper" (D 512, 6 x 1024 with 16 heads, 16 x 1792, text 512: 114.39 M
  // + 270.88 M parameters); Status::invalid_argument otherwise.
  static GeneratorConfig preset(const std::string& name);
  std::string to_json() const;
  // Missing keys keep their defaults, but for transformer.residual_dropout: 0, as the model of a
  // config written before it existed was trained; Status::format_error on malformed JSON.
  static GeneratorConfig from_json(const std::string& json);
  void check() const;  // Status::invalid_argument naming the inconsistent field
};

// One training batch, on the host: AE latents [B, L, D] (rows of padded tokens are ignored),
// lengths[b] in [1, L] valid tokens, text embeddings [B, condition].
struct GeneratorBatch {
  int batch = 0, length = 0;
  std::vector<float> latents;
  std::vector<int> lengths;
  std::vector<float> text;
};

// What the training mask does with each token (model-spec §3.2).
enum class TokenRole : uint8_t {
  visible,     // an input to the transformer, not in the loss
  mask_token,  // masked: input replaced by the learned mask token
  noise,       // masked: input replaced by N(0, I) noise
  kept,        // masked: input keeps the true latent
  padding,
};
inline bool in_loss(TokenRole r) {
  return r == TokenRole::mask_token || r == TokenRole::noise || r == TokenRole::kept;
}

struct TrainingMask {
  std::vector<TokenRole> roles;      // [B * L]
  std::vector<uint8_t> text_dropped;  // [B]: 1 = the sample is trained unconditionally
};

// Per sample: u ~ U(0, 1), n = clamp(round(m cos(pi/2 u)), 1, m) of its m valid tokens masked,
// chosen by a random order; masked tokens split into the three corruptions by the config's
// shares; text dropped with probability cfg_drop. All from Philox sub-streams of `seed`.
// The released code rounds on the padded length L and then ANDs with the valid tokens, which can
// leave a short clip without a masked token; counting on m keeps the expected ratio per valid
// token and guarantees one.
TrainingMask training_mask(const GeneratorConfig& config, const std::vector<int>& lengths,
                           int length, uint64_t seed);

// A shard of a global training batch (data-parallel training, train/replicas.h): the batch given
// to Generator::forward is samples [first, first + its size) of a global batch with these lengths.
// The shard draws the whole batch's masks, corruptions, noise tokens, flow times and flow noise for
// its own samples (they are positional in the batch and in its loss tokens, and every replica
// computes the whole batch's mask on the host, so no replica needs another's), and its loss is
// replicas x (its loss tokens / the batch's) x its mean: the mean of the shards' losses and
// gradients is the whole batch's, however unequally the masked tokens fall. The transformer's
// dropout is the one draw that is the shard's own (another stream for first > 0).
struct GeneratorShard {
  std::vector<int> lengths;  // of the whole batch; empty: the batch is the whole batch
  int first = 0;
  int replicas = 1;
};

enum class OdeSolver { euler, heun };
struct FlowSampling {
  int steps = 32;
  OdeSolver solver = OdeSolver::euler;
  float guidance_scale = 1.0f;  // CFG: v = v_u + s (v_c - v_u)
};

// The Philox sub-streams of a training step's seed (philox::derive_seed(step_seed, stream)).
enum GeneratorStream : uint64_t {
  kStreamMaskRatio = 1, kStreamOrder, kStreamCorrupt, kStreamCorruptNoise, kStreamTextDrop,
  kStreamTransformer, kStreamFlowTime, kStreamFlowNoise,
};

class Generator {
 public:
  // Declares, allocates and initialises (spec init) the parameters: transformer under
  // "transformer.", head under "head."; deterministic in seed.
  Generator(Context& ctx, const GeneratorConfig& config, uint64_t seed);
  ~Generator();
  Generator(const Generator&) = delete;
  Generator& operator=(const Generator&) = delete;

  const GeneratorConfig& config() const { return config_; }
  ParamStore& params() { return params_; }
  const ParamStore& params() const { return params_; }
  int64_t transformer_parameters() const;
  int64_t head_parameters() const;

  // Training: masks, corrupts and runs transformer + head on the batch, leaving the flow loss on
  // the device (loss(), one element); nothing is read back. Deterministic in step_seed. With
  // train = false the transformer's dropout is off (a held-out loss), all else the same. With a
  // shard, the batch is that shard of a global batch (GeneratorShard).
  void forward(const GeneratorBatch& batch, uint64_t step_seed, bool train = true,
               const GeneratorShard& shard = {});
  Tensor loss() const;
  float read_loss() const;  // synchronises
  // Gradients of the last forward's loss, accumulated (+=) into params().grads.
  void backward();
  // The mask the last forward used.
  const TrainingMask& last_mask() const;

  // Inference pass of the transformer: tokens [B, L, D] on the device (any values on masked and
  // padded rows), masked[b * L + l] = 1 where the mask token goes in, text [B, condition] on the
  // host. With guidance the batch runs as 2B samples, the second B with zero text, and the result
  // is [2B, L, W] (conditional first); without, [B, L, W]. A view valid until the next call.
  Tensor condition_tokens(const Tensor& tokens, const std::vector<uint8_t>& masked,
                          const std::vector<int>& lengths, const std::vector<float>& text,
                          bool guidance);
  // Integrates dx/dt = v(x, t, z) from noise [M, D] at t = 0 to t = 1 with `steps` fixed steps,
  // z_cond [M, W] per token; with z_uncond [M, W] (non-empty) both halves start from the same
  // noise in one head pass of 2M rows and v = v_u + s (v_c - v_u). Returns x(1) [M, D], a view
  // valid until the next call.
  Tensor sample_flow(const Tensor& z_cond, const Tensor& z_uncond, const Tensor& noise,
                     const FlowSampling& sampling);
  // One evaluation of the (guided) velocity at x [M, D] and time t, as sample_flow uses it.
  Tensor velocity(const Tensor& x, float t, const Tensor& z_cond, const Tensor& z_uncond,
                  float guidance_scale);

  struct Impl;

 private:
  Context& ctx_;
  GeneratorConfig config_;
  ParamStore params_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace coamd::models
