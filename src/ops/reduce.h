// Deterministic two-stage reductions shared by the op launchers (bias gradients, loss means,
// gradient norms): partial sums over fixed slices, then one work-item sums the partials.
#pragma once

#include <cstdint>

#include "runtime/context.h"

namespace coamd::ops {

// out[c] = (or += when accumulate) the sum over r of in[r, c], for a dense [rows, cols] `in`.
// Long columns get a scratch buffer of partial sums for the duration of the call.
void column_sums(Context& ctx, const Tensor& out, const Tensor& in, int rows, int cols,
                 bool accumulate);

// Elements of scratch that l2_norm needs for an input of n elements.
size_t l2_norm_scratch_size(int64_t n);
// out[0] = sqrt(sum of in^2) over all of `in`; `scratch` holds the partial sums.
void l2_norm(Context& ctx, const Tensor& out, const Tensor& in, const Tensor& scratch);

}  // namespace coamd::ops
