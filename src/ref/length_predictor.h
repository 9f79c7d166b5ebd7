// Double reference of models::LengthPredictor (same layers, parameter names and dropout streams).
#pragma once

#include <cstdint>
#include <vector>

#include "models/length_predictor.h"
#include "ref/params.h"

namespace coamd::ref {

struct LengthPredictorLayer {
  Mat lin, ln, act, out;
  Vec mean, rstd, drop;
};
struct LengthPredictorForward {
  std::vector<LengthPredictorLayer> layers;
  Mat logits;
};
// text [B, input]; dropout when train.
LengthPredictorForward length_predictor_forward(const models::LengthPredictorConfig& config,
                                                const ParamMap& params, const Mat& text,
                                                bool train, uint64_t seed);
// The mean cross-entropy against targets and, with grads, every parameter's gradient.
double length_predictor_loss(const models::LengthPredictorConfig& config, const ParamMap& params,
                             const Mat& text, const std::vector<int32_t>& targets, bool train,
                             uint64_t seed, ParamMap* grads = nullptr);

}  // namespace coamd::ref
