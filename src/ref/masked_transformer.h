// Double reference of models::masked_transformer (same formula, config and parameter names): the
// input corruption, input Linear, positions, dropout, condition Linear and a stack of
// ref::transformer_block.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "models/masked_transformer.h"
#include "ref/params.h"
#include "ref/transformer_block.h"

namespace coamd::ref {

struct MaskedTransformerForward {
  Mat x_in, h, c, out;
  Vec drop;  // the input dropout's multiplier per element (ones without dropout)
  std::vector<Mat> inputs;  // of each block
  std::vector<TransformerBlockParams> blocks;
  std::vector<TransformerBlockForward> fwd;
};
// tokens [B*L, D], keep and masked [B*L], text [B, condition]; dropouts when train, from the
// streams of models::masked_transformer_forward.
MaskedTransformerForward masked_transformer_forward(const models::MaskedTransformerConfig& config,
                                                    const ParamMap& params, const std::string& prefix,
                                                    const Mat& tokens, const Vec& keep,
                                                    const Vec& masked, const Mat& text,
                                                    const std::vector<int>& lengths, bool train,
                                                    uint64_t seed);
// d_out [B*L, W] -> the parameter gradients.
ParamMap masked_transformer_backward(const models::MaskedTransformerConfig& config,
                                     const ParamMap& params, const std::string& prefix,
                                     const Mat& d_out, const MaskedTransformerForward& fwd,
                                     const Vec& masked, const Mat& text, bool train);

}  // namespace coamd::ref
