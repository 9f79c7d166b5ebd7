// Multi-head bidirectional scaled dot-product attention with a key-padding mask, on top of the
// batched GEMMs of src/blas/gemm.h. Tokens are [B, L, H*Dh] (heads side by side in each row);
// internally each (batch, head) pair becomes one dense head-major matrix so QK^T and PV are single
// strided-batched GEMMs over B*H.
#pragma once

#include <cstddef>
#include <cstdint>

#include "runtime/context.h"

namespace coamd::ops {

struct AttentionShape {
  int batch = 0, length = 0, heads = 0, head_dim = 0;
  // Distance between token rows of q, k, v and d_q, d_k, d_v (0 means heads * head_dim): with
  // 3 * heads * head_dim they are read from / written into one fused [B, L, 3*H*Dh] projection.
  int64_t qkv_stride = 0;
};

// Floats of scratch memory both passes need (the backward needs the most; the forward uses a
// prefix): 5 * B*L*H*Dh + B*H*L*L, plus another B*H*L*L when dropout_p > 0.
size_t attention_workspace_size(const AttentionShape& shape, float dropout_p);

// out [B, L, H*Dh] = softmax(q k^T / sqrt(Dh), keys j >= lengths[b] masked) v per head, with
// dropout of the attention probabilities (p = dropout_p, Philox stream `seed` from element
// `offset`, over the [B, H, L, L] probabilities in order). Saves probs [B, H, L, L] (before
// dropout) for the backward. lengths is int32 [B], clamped to [0, L]; a sample with length 0 has
// all keys masked and gets zero output. Padded query rows are computed like the others.
void attention_forward(Context& ctx, const AttentionShape& shape, const Tensor& out,
                       const Tensor& probs, const Tensor& workspace, const Tensor& q,
                       const Tensor& k, const Tensor& v, const Tensor& lengths, float dropout_p,
                       uint64_t seed, uint64_t offset = 0);

// d_q, d_k, d_v are overwritten (only their own columns when qkv_stride is wider). The dropout
// arguments must repeat the forward's: the mask is regenerated, not stored. lengths is only
// checked: masked probabilities are zero, so their gradients vanish by themselves.
void attention_backward(Context& ctx, const AttentionShape& shape, const Tensor& d_q,
                        const Tensor& d_k, const Tensor& d_v, const Tensor& workspace,
                        const Tensor& d_out, const Tensor& q, const Tensor& k, const Tensor& v,
                        const Tensor& probs, const Tensor& lengths, float dropout_p, uint64_t seed,
                        uint64_t offset = 0);

}  // namespace coamd::ops
