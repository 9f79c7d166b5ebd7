// Double reference of models::Evaluator (same layers, parameter names and dropout streams).
#pragma once

#include <cstdint>
#include <vector>

#include "models/evaluator.h"
#include "ref/params.h"

namespace coamd::ref {

// The motion tower's embeddings [B, E] for motion [B * frames, motion_dim] with frame lengths;
// dropout when train. With d_embedding and grads, the gradients of <embeddings, d_embedding> with
// respect to the tower's parameters are added to *grads.
Mat evaluator_motion(const models::EvaluatorConfig& config, const ParamMap& params,
                     const Mat& motion, int frames, const std::vector<int>& lengths, bool train,
                     uint64_t seed, const Mat* d_embedding = nullptr, ParamMap* grads = nullptr);

// The text tower's embeddings [B, E] for words [B * tokens, word] and POS one-hots
// [B * tokens, pos] with token lengths (B = lengths.size()); gradients as above.
Mat evaluator_text(const models::EvaluatorConfig& config, const ParamMap& params, const Mat& words,
                   const Mat& pos, const std::vector<int>& lengths,
                   const Mat* d_embedding = nullptr, ParamMap* grads = nullptr);

}  // namespace coamd::ref
