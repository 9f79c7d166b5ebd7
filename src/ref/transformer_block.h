// Double reference of one DiT adaLN-Zero block, the twin of models::transformer_block (same
// formula, config and parameter names), composed of the other ref:: functions.
#pragma once

#include <cstdint>
#include <vector>

#include "models/transformer_block.h"
#include "ref/ref.h"

namespace coamd::ref {

// Weights [out, in]; as gradients, this call's contributions.
struct TransformerBlockParams {
  Mat ada_w, q_w, k_w, v_w, o_w, fc1_w, fc2_w;
  Vec ada_b, q_b, k_b, v_b, o_b, fc1_b, fc2_b;
};

// The seven Linear layers under the names models::transformer_block_declare gives their
// parameters ("<name>.weight", "<name>.bias"), in declaration order.
struct TransformerBlockLinear {
  const char* name;
  Mat TransformerBlockParams::*weight;
  Vec TransformerBlockParams::*bias;
};
const std::vector<TransformerBlockLinear>& transformer_block_linears();

// out [B*L, W]; the rest is what the backward reads. ada [B, 6W] holds the chunks in the order of
// models/transformer_block.h; drop is the attention dropout multiplier (empty without dropout) and
// residual_drop [B*L, W] the residual dropout's (0 or 1/(1-p)); o is after residual dropout.
struct TransformerBlockForward {
  Mat out, s, ada, ln1, h1, q, k, v, att, probs, o, x1, ln2, h2, f1, g1, f2, drop, residual_drop;
  Vec mean1, rstd1, mean2, rstd2;
};
// x [B*L, W], c [B, W]; keys j >= lengths[b] are masked; dropouts from the Philox streams of
// models::transformer_block_forward for `seed`.
TransformerBlockForward transformer_block_forward(const models::TransformerBlockConfig& config,
                                                  const TransformerBlockParams& params,
                                                  const Mat& x, const Mat& c,
                                                  const std::vector<int>& lengths, uint64_t seed);

// The key mask is in fwd.probs already, so lengths are not needed again.
struct TransformerBlockBackward {
  Mat d_x, d_c;
  TransformerBlockParams grads;
};
TransformerBlockBackward transformer_block_backward(const models::TransformerBlockConfig& config,
                                                    const Mat& d_y,
                                                    const TransformerBlockForward& fwd,
                                                    const TransformerBlockParams& params,
                                                    const Mat& x, const Mat& c);

}  // namespace coamd::ref
