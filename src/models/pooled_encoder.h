// A transformer encoder pooled by a learned query token: the body of every recognizer tower (the
// three motion streams and the text encoder; model-spec §5). For an embedded sequence
// e [B, L, W] with lengths n_b:
//   h   = Dropout([query; e] + sinusoidal positions 0..L)      query prepended, never masked
//   h   = encoder layers (post-norm, key padding: keys j >= n_b + 1 masked)
//   out = Linear(W -> E)(LN(h[:, 0]))                          the query token's row only
// Parameters: "<prefix>query" [W] (init N(0, 1)), "<prefix>layer<i>.*" (models/encoder_layer.h),
// "<prefix>norm.*" [W], "<prefix>proj.*" [E, W] / [E].
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "models/encoder_layer.h"
#include "models/slots.h"
#include "runtime/context.h"

namespace coamd::models {

struct PooledEncoderConfig {
  EncoderLayerConfig layer;
  int layers = 8;
  int out = 512;  // E
  int width() const { return layer.width; }
};

// Dropout sites the encoder uses from first_site on: the input dropout, then each layer's.
int pooled_encoder_dropout_sites(const PooledEncoderConfig& config);

void pooled_encoder_declare(ParamStore& store, const std::string& prefix,
                            const PooledEncoderConfig& config);
int64_t pooled_encoder_parameter_count(const PooledEncoderConfig& config);

// The activations of one encoder for batch x length (L without the query token), in an arena of
// its own: the passes below read and write them.
class PooledEncoder {
 public:
  PooledEncoder(Context& ctx, const PooledEncoderConfig& config, const ParamStore& store,
                std::string prefix);

  // Sizes the arena (a no-op when unchanged) and fills the constant tensors.
  void prepare(int batch, int length);
  int batch() const { return batch_; }
  int length() const { return length_; }

  // The embedded input [B, L, W] to fill before forward (an arena view).
  const Tensor& input() const { return buf_.input; }
  // lengths[b] in [1, L] valid tokens. Returns out [B, E] (an arena view).
  const Tensor& forward(const std::vector<int>& lengths, bool train, uint64_t seed, int first_site);
  // d_out [B, E] -> d_input [B, L, W] (overwritten, an arena view). Parameter gradients
  // accumulate into the store's gradients when `param_grads`, else none is touched.
  const Tensor& backward(const Tensor& d_out, bool param_grads);

 private:
  struct Params {
    Tensor query, norm_w, norm_b, proj_w, proj_b;
  };
  Params params(bool grads) const;

  Context& ctx_;
  PooledEncoderConfig config_;
  const ParamStore& store_;
  std::string prefix_;
  int batch_ = 0, length_ = 0;
  std::unique_ptr<Arena> arena_;
  std::vector<EncoderLayerActs> layers_;
  EncoderLayerScratch scratch_;
  // The tensors around the layers (their slots in pooled_encoder.cpp).
  struct Buffers {
    Tensor input, ones, positions, cat, query_in, rest, h0, pooled, mean, rstd, normed, out,
        d_normed, d_pooled, zeros, d_h, d_query_in, d_input, lengths;
  };
  static std::vector<Slot<Buffers>> buffer_slots(int64_t B, int64_t L, int64_t W, int64_t E);
  Buffers buf_;
  StagedUpload<int32_t> upload_lengths_;
  // The last forward's arguments, repeated by the backward.
  bool train_ = false;
  uint64_t seed_ = 0;
  int first_site_ = 0;
};

}  // namespace coamd::models
