// Embedding: rows of a table [V, D] picked by int32 ids [N].
#pragma once

#include <cstdint>
#include <vector>

#include "runtime/context.h"

namespace coamd::ops {

// out[n] = table[ids[n]]. The ids are read back to the host and checked against V (one small
// blocking read): an id outside [0, V) is a Status::invalid_argument naming 'ids'.
void embedding_forward(Context& ctx, const Tensor& out, const Tensor& table, const Tensor& ids);
// The same for ids whose values the caller holds on the host (what it uploaded into `ids`): they
// are checked there, without the read-back, so the queue keeps running.
void embedding_forward(Context& ctx, const Tensor& out, const Tensor& table, const Tensor& ids,
                       const std::vector<int32_t>& host_ids);
// d_table[v] += sum of d_out[n] over the n with ids[n] == v (accumulates, deterministic).
// Ids outside [0, V) contribute nothing.
void embedding_backward(Context& ctx, const Tensor& d_table, const Tensor& d_out, const Tensor& ids);

}  // namespace coamd::ops
