// Numerically stable softmax over the last `cols` entries of each row (rows = numel / cols).
// A row that is entirely -inf (fully masked) gives zeros, not NaN.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

// out may alias in.
void softmax_forward(Context& ctx, const Tensor& out, const Tensor& in, int cols);
// Rows of `cols` where only the first lengths[r / rows_per_length] (clamped to [0, cols]) entries
// take part; the others are written as zeros (attention's key-padding mask). lengths is int32.
void softmax_masked_forward(Context& ctx, const Tensor& out, const Tensor& in,
                            const Tensor& lengths, int cols, int rows_per_length);
// d_in = out * (d_out - <d_out, out>) per row (overwrites; d_in may alias d_out). It serves the
// masked forward too: masked entries have out = 0 and get zero gradient.
void softmax_backward(Context& ctx, const Tensor& d_in, const Tensor& d_out, const Tensor& out,
                      int cols);

// The gradient through softmax followed by dropout, from out = softmax(x), kept = dropout(out)
// and d_kept: d_in = kept * d_kept - out * <d_kept, kept> per row, which needs no mask (attention
// saves a second pass over its Philox stream). Overwrites; d_in may alias d_kept.
void softmax_dropout_backward(Context& ctx, const Tensor& d_in, const Tensor& d_kept,
                              const Tensor& out, const Tensor& kept, int cols);

}  // namespace coamd::ops
