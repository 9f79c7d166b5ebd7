// Guided coarse-to-fine generation (paper §3.3, eq. 6-8; model-spec §3.3, §5.1) and motion editing
// (model-spec §7): the host scheduler over the generator's inference passes, the autoencoder's
// decoder and the recognizer's guidance gradient.
//
// One step k of K for a batch of samples, each with its own token length l_b and its own tokens
// to generate (all l_b of them, or an edit region of m_b):
//   1. the n_k = schedule(K, m_b)[k] first tokens of the sample's random order (drawn once) are
//      masked; the transformer runs on the batch, conditional and (with CFG) unconditional in one
//      batch of 2B;
//   2. every masked token is sampled by the flow head's ODE from its own noise, both halves from
//      the same noise, v = v_u + s (v_c - v_u);
//   3. guidance (eq. 7-8): z is decoded by the AE per sample at its own length (4 l_b frames), S is
//      the recognizer's weighted cosine against the caption's text embedding, g = dS/dz through
//      recognizer and decoder, and z += gamma g / (||g||_2 + 1e-8) on the tokens predicted in this
//      step only (the norm over the sample's valid tokens);
//   4. the first n_{k+1} tokens of the order are masked again; the others are final.
// The text condition of the generator is the recognizer's text embedding: one text encoder serves
// both. Kept tokens (outside an edit region) are never written.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "data/motion.h"
#include "data/normalization.h"
#include "generate/cleanup.h"
#include "models/autoencoder.h"
#include "models/generator.h"
#include "models/recognizer.h"
#include "runtime/context.h"

namespace coamd::generate {

// n_k for k = 0..K-1: max(1, round(cos(pi/2 k/(K-1)) l)) still-masked tokens at step k (K = 1:
// the single step predicts all l). Status::invalid_argument for K < 1 or l < 1.
std::vector<int> cosine_schedule(int steps, int tokens);

// The CFG scale of model-spec §3.3 for HumanML3D (KIT: 2.5): what a generator samples with when
// neither its bundle nor the caller names one.
inline constexpr float kPaperCfgScale = 4.5f;

// The three networks with the statistics of their inputs (each checkpoint carries its own).
struct Models {
  models::Autoencoder& ae;
  const data::NormStats& ae_stats;
  models::Recognizer& mar;
  const data::NormStats& mar_stats;
  models::Generator& generator;
  float cfg_scale = kPaperCfgScale;  // the generator's own CFG scale (its bundle's sampling.cfg_scale)
};

// Which recognizer embeddings the guidance score S sums (paper tables 7 and 8), by the streams
// named: "jbm" the paper's 0.7 fused + 0.1 each of joint, bone and motion; "j", "jb" or "jm" the
// cosines of the named streams alone with equal weights ("j" = GuidanceWeights::joint_only()), no
// fused term, since the fused embedding mixes all three streams. Status::invalid_argument otherwise.
models::GuidanceWeights guidance_weights_by_name(const std::string& streams);

struct GenerateOptions {
  int steps = 12;  // K (CoAMD's eval config; MARDM uses 18)
  // The ODE: Heun with 16 steps, chosen by measurement (README, benchmarks/quality/ode_choice.sh):
  // the 32 head evaluations of the paper's Euler 32, with a fifth of its distance to a converged
  // solution. The CFG scale NaN (the default) takes the generator's own (Models::cfg_scale): the
  // scale that suits a model depends on its data and size (the paper: 4.5 HumanML3D, 2.5 KIT).
  models::FlowSampling flow{16, models::OdeSolver::heun, std::numeric_limits<float>::quiet_NaN()};
  bool guidance = true;
  float gamma = 1.0f;  // paper appendix A.3
  models::GuidanceWeights weights;  // J+B+M (0.7 fused, 0.1 each stream); joint_only() for J
  bool guidance_at_end = false;     // one guidance step after the loop (table 8, w/o autoregression)
  uint64_t seed = 0;                // sample b draws from philox::derive_seed(seed, b)
  bool cleanup = true;              // generate/cleanup.h on the decoded motions; false: the network's own
  std::function<void(int step, int steps)> progress;  // called before each step (0-based)
};

// One sample to generate. tokens: its length l in latent tokens (frames = 4 l). For editing,
// latents [l, D] holds the given tokens and generate[l] = 1 marks those to generate (empty: all).
struct Request {
  std::string text;
  int tokens = 0;
  std::vector<float> latents;
  std::vector<uint8_t> generate;
};

struct Sample {
  std::vector<float> latents;       // [l, D]
  data::Motion motion;              // decoded, denormalised: metres; cleaned unless options.cleanup is off
  CleanupReport cleanup;            // what the clean-up changed (zeros without it)
  std::vector<float> scores;        // S at each guidance update, before the update is applied
};

// The CFG scale generation uses: options.flow.guidance_scale, or the generator's own when NaN.
float cfg_scale(const GenerateOptions& options, const Models& models);

// Runs the loop over the batch. Status::invalid_argument for an empty text, a length outside
// [1, max_tokens] or mismatched edit tensors; the models must agree on D and the text size.
std::vector<Sample> generate(Context& ctx, const Models& models, const std::vector<Request>& requests,
                             const GenerateOptions& options, int max_tokens = 49);

// The recognizer's text embeddings [N, E] of texts, scaled to unit length as the generator's
// trainer conditions on them (train/gen_inputs: eval::embed_texts); the guidance target too (its
// cosine ignores the scale).
std::vector<float> text_embeddings(Context& ctx, models::Recognizer& mar, const std::vector<std::string>& texts);

// The guidance score S and g = dS/dz of latents [B, L, D] (rows past lengths[b] ignored, their
// gradient zero) against text embeddings [B, E]: each sample decoded at its own length.
struct GuidanceGradient {
  std::vector<float> score;     // [B]
  std::vector<float> gradient;  // [B, L, D]
};
GuidanceGradient guidance_gradient(Context& ctx, const Models& models, const std::vector<float>& latents,
                                   const std::vector<int>& lengths, int length,
                                   const std::vector<float>& text, const models::GuidanceWeights& weights);

// Latents [B, L, D] -> joint positions in metres, each sample decoded at its own length.
std::vector<data::Motion> decode_motions(Context& ctx, const Models& models, const std::vector<float>& latents,
                                         const std::vector<int>& lengths, int length);

}  // namespace coamd::generate
