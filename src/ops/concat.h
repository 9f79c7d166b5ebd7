// Concatenation along the last (feature) dimension: parts [..., C_i] -> out [..., sum C_i], all
// leading dimensions equal (typically [rows, C_i] or [B, T, C_i]).
#pragma once

#include <vector>

#include "runtime/context.h"

namespace coamd::ops {

void concat_forward(Context& ctx, const Tensor& out, const std::vector<Tensor>& parts);
// d_parts[i] = the columns of d_out that parts[i] filled (overwrites).
void concat_backward(Context& ctx, const std::vector<Tensor>& d_parts, const Tensor& d_out);
// Splitting along the last dimension is concat's backward: parts[i] = its columns of in.
inline void split_forward(Context& ctx, const std::vector<Tensor>& parts, const Tensor& in) {
  concat_backward(ctx, parts, in);
}

}  // namespace coamd::ops
