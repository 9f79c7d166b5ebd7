// The masked autoregressive transformer (model-spec §3, paper §3.2 eq. 3: h = T(z_um, c)):
//   x_in = keep * tokens + masked * mask_token          (per token; padded tokens have both 0)
//   h    = Dropout(Linear(D -> W)(x_in) + PE)            (PE: ops::sinusoidal_positions)
//   c    = Linear(cond_dim -> W)(text)                   (the adaLN condition of every block)
//   h    = block_{N-1}(... block_0(h, c) ...)            (models/transformer_block, key padding)
// No final LayerNorm: h [B, L, W] is the per-token condition of the flow head. The paper has 6
// layers (its eval config too); the released training script builds the class default of 8.
// llm.c layout as models/transformer_block.h.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "models/transformer_block.h"
#include "runtime/context.h"
#include "runtime/tensor.h"

namespace coamd::models {

struct MaskedTransformerConfig {
  int channels = 512;   // D: latent channels of a token
  int width = 1024;     // W
  int layers = 6;
  int heads = 16;
  int ffn = 4096;
  int condition = 512;  // size of the text embedding
  float dropout = 0.2f;            // after the positional encoding
  float attention_dropout = 0.2f;  // inside every block
  float residual_dropout = 0.2f;   // of every block's attention branch
  float eps = 1e-6f;
  TransformerBlockConfig block(bool train) const {
    return {width, heads, ffn, train ? attention_dropout : 0.0f, train ? residual_dropout : 0.0f,
            eps};
  }
};

struct MaskedTransformerParams {
  Tensor mask_token, in_w, in_b, cond_w, cond_b;  // mask_token [D]; weights [out, in]
  std::vector<TransformerBlockParams> blocks;
};

// Declares "<prefix>mask_token", "<prefix>input.*", "<prefix>cond.*", "<prefix>block<l>.*".
void masked_transformer_declare(ParamStore& store, const std::string& prefix,
                                const MaskedTransformerConfig& config);
MaskedTransformerParams masked_transformer_params(const ParamStore& store, const std::string& prefix,
                                                  const MaskedTransformerConfig& config, bool grads);
// The spec's initialisation: Linear weights N(0, 0.02), biases 0, every adaLN projection 0 (the
// blocks start as the identity), mask token 0; deterministic in seed.
void masked_transformer_init(Context& ctx, const ParamStore& store, const std::string& prefix,
                             const MaskedTransformerConfig& config, uint64_t seed);

// ones and positions are constants written by masked_transformer_acts; out() is the output.
struct MaskedTransformerActs {
  Tensor ones, keep_wide, mask_part, x_in, positions, h_in, h, c;
  std::vector<TransformerBlockActs> blocks;
  const Tensor& out() const { return blocks.back().out; }
};
struct MaskedTransformerScratch {
  TransformerBlockScratch block;
  Tensor d_h, d_c, d_c_part, d_x_in;
};

size_t masked_transformer_acts_size(const MaskedTransformerConfig& config, int batch, int length);
size_t masked_transformer_scratch_size(const MaskedTransformerConfig& config, int batch, int length);
// Allocates and writes the constants (positions, ones): enqueues device work.
MaskedTransformerActs masked_transformer_acts(Context& ctx, Arena& arena,
                                              const MaskedTransformerConfig& config, int batch,
                                              int length);
MaskedTransformerScratch masked_transformer_scratch(Arena& arena, const MaskedTransformerConfig& config,
                                                    int batch, int length);

// Philox stream of layer l's attention dropout, derived from the pass's seed (the input dropout
// uses `seed` itself).
uint64_t masked_transformer_layer_seed(uint64_t seed, int layer);

// tokens [B, L, D]; keep and masked [B*L] are 0/1 per token (see the formula); text [B, cond_dim]
// (zeros = unconditional); lengths int32 [B] mask the keys. Dropouts only when train.
void masked_transformer_forward(Context& ctx, const MaskedTransformerConfig& config,
                                const MaskedTransformerActs& acts,
                                const MaskedTransformerParams& params, const Tensor& tokens,
                                const Tensor& keep, const Tensor& masked, const Tensor& text,
                                const Tensor& lengths, bool train, uint64_t seed);
// d_out [B, L, W] -> parameter gradients (+=), mask token's
// included. Tokens and text are data: they get no gradients. Arguments as in the forward.
void masked_transformer_backward(Context& ctx, const MaskedTransformerConfig& config,
                                 const MaskedTransformerParams& grads,
                                 const MaskedTransformerScratch& scratch, const Tensor& d_out,
                                 const MaskedTransformerActs& acts,
                                 const MaskedTransformerParams& params, const Tensor& masked,
                                 const Tensor& text, const Tensor& lengths, bool train,
                                 uint64_t seed);

}  // namespace coamd::models
