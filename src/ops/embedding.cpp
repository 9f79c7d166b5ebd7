#include "ops/embedding.h"

#include <string>

#include "ops/check.h"

namespace coamd::ops {
namespace {

struct Sizes {
  int n, vocab, dim;
};

// rows [N, D] are gathered from (or scattered into) table [V, D] by ids [N].
Sizes check_shapes(const char* op, const Tensor& rows, const Tensor& table, const Tensor& ids) {
  require(table.rank() == 2, std::string(op) + ": tensor '" + table.name + "' has shape " +
                                 shape_string(table.shape) + ", expected [V, D]");
  require(ids.rank() == 1 && ids.dtype == DType::i32,
          std::string(op) + ": tensor '" + ids.name + "' " + shape_string(ids.shape) +
              " must be a 1-D int32 tensor of ids");
  require_shape(rows, {ids.shape[0], table.shape[1]}, op);
  checked_int(op, table.numel());
  checked_int(op, rows.numel());
  return {static_cast<int>(ids.shape[0]), static_cast<int>(table.shape[0]),
          static_cast<int>(table.shape[1])};
}

}  // namespace

void embedding_forward(Context& ctx, const Tensor& out, const Tensor& table, const Tensor& ids) {
  check_shapes("embedding_forward", out, table, ids);
  embedding_forward(ctx, out, table, ids, download_i32(ctx, ids));
}

void embedding_forward(Context& ctx, const Tensor& out, const Tensor& table, const Tensor& ids,
                       const std::vector<int32_t>& host_ids) {
  const Sizes s = check_shapes("embedding_forward", out, table, ids);
  require(host_ids.size() == static_cast<size_t>(s.n),
          "embedding_forward: " + std::to_string(host_ids.size()) + " host ids for tensor '" +
              ids.name + "' of " + std::to_string(s.n));
  for (int k = 0; k < s.n; ++k)
    if (host_ids[k] < 0 || host_ids[k] >= s.vocab)
      fail(Status::invalid_argument,
           "embedding_forward: tensor '" + ids.name + "' holds id " + std::to_string(host_ids[k]) +
               " at position " + std::to_string(k) + ", outside tensor '" + table.name + "' of " +
               std::to_string(s.vocab) + " rows");
  ctx.launch("embedding", "embedding_forward", Range::linear(s.n), out, table, ids, s.n,
             s.vocab, s.dim);
}

void embedding_backward(Context& ctx, const Tensor& d_table, const Tensor& d_out, const Tensor& ids) {
  const Sizes s = check_shapes("embedding_backward", d_out, d_table, ids);
  ctx.launch("embedding", "embedding_backward", Range::linear(s.vocab),
             d_table, d_out, ids, s.n, s.vocab, s.dim);
}

}  // namespace coamd::ops
