// One post-norm transformer encoder layer, the layer of PyTorch's TransformerEncoder with
// norm_first = False (model-spec §5, the recognizer's towers), composed from the ops:
//   qkv = in_proj(x)                                    fused [B, L, 3W], PyTorch's layout
//   x1  = LN1(x + Dropout(out_proj(MHA(q, k, v, key padding by lengths, attention dropout))))
//   out = LN2(x1 + Dropout(linear2(Dropout(GELU(linear1(x1))))))
// LNs are affine (PyTorch's eps 1e-5). GELU is the tanh form (ops::activation has no erf form;
// the two differ by < 1e-3). All four dropouts share one p and draw from Philox stream `seed` at
// offsets encoder_layer_dropout_offset(first_site + k), k = 0 (attention) .. 3.
// llm.c layout as models/transformer_block.h: parameters in a ParamStore under a prefix, the
// activations and the backward's scratch as arena views, both passes explicit.
#pragma once

#include <cstdint>
#include <string>

#include "runtime/context.h"
#include "runtime/tensor.h"

namespace coamd::models {

struct EncoderLayerConfig {
  int width = 512;
  int heads = 8;  // must divide width
  int ffn = 1024;
  float dropout = 0.0f;  // attention probabilities, both residual branches and inside the FFN
  float eps = 1e-5f;
  int head_dim() const { return width / heads; }
};

// Dropout sites per layer; site s draws from stream offset s * 2^40.
constexpr int kEncoderLayerDropoutSites = 4;
inline uint64_t encoder_layer_dropout_offset(int site) { return static_cast<uint64_t>(site) << 40; }

// Parameters (or, from the gradient buffer, their gradients); weights [out, in]. A view set with
// empty members is allowed as `grads` of the backward: those gradients are skipped.
struct EncoderLayerParams {
  Tensor in_w, in_b, out_w, out_b, norm1_w, norm1_b, fc1_w, fc1_b, fc2_w, fc2_b, norm2_w, norm2_b;
};

// Declares "<prefix>in_proj.weight" [3W, W], "<prefix>in_proj.bias", "<prefix>out_proj.*",
// "<prefix>norm1.*", "<prefix>linear1.*", "<prefix>linear2.*", "<prefix>norm2.*".
void encoder_layer_declare(ParamStore& store, const std::string& prefix,
                           const EncoderLayerConfig& config);
// Parameter count of one layer (for preset arithmetic without a store).
int64_t encoder_layer_parameter_count(const EncoderLayerConfig& config);
EncoderLayerParams encoder_layer_params(const ParamStore& store, const std::string& prefix,
                                        bool grads);

// What the forward saves; `out` [B, L, W] is the layer's output.
struct EncoderLayerActs {
  Tensor qkv, att, probs, o, r1, mean1, rstd1, x1, f1, g1, gd, f2, r2, mean2, rstd2, out, workspace;
};
// The backward's temporaries (one set serves a stack of layers).
struct EncoderLayerScratch {
  Tensor d_r2, d_f2, d_gd, d_g1, d_x1, d_r1, d_o, d_att, d_qkv;
};

size_t encoder_layer_acts_size(const EncoderLayerConfig& config, int batch, int length);
size_t encoder_layer_scratch_size(const EncoderLayerConfig& config, int batch, int length);
EncoderLayerActs encoder_layer_acts(Arena& arena, const EncoderLayerConfig& config, int batch,
                                    int length);
EncoderLayerScratch encoder_layer_scratch(Arena& arena, const EncoderLayerConfig& config,
                                          int batch, int length);

// x [B, L, W], lengths int32 [B] (keys j >= lengths[b] masked). `train` = false turns every
// dropout off.
void encoder_layer_forward(Context& ctx, const EncoderLayerConfig& config,
                           const EncoderLayerActs& acts, const EncoderLayerParams& params,
                           const Tensor& x, const Tensor& lengths, bool train, uint64_t seed,
                           int first_site);
// d_x [B, L, W] is overwritten and may alias d_y; parameter gradients accumulate (+=), or are
// skipped where `grads` has empty members. Arguments must repeat the forward's.
void encoder_layer_backward(Context& ctx, const EncoderLayerConfig& config, const Tensor& d_x,
                            const EncoderLayerParams& grads, const EncoderLayerScratch& scratch,
                            const Tensor& d_y, const EncoderLayerActs& acts,
                            const EncoderLayerParams& params, const Tensor& x,
                            const Tensor& lengths, bool train, uint64_t seed, int first_site);

}  // namespace coamd::models
