#include "ops/reduce.h"

#include <algorithm>
#include <string>

#include "ops/check.h"

namespace coamd::ops {
namespace {

// Rows per first-stage work-item: long enough to amortise the second stage, short enough that
// [rows, cols] with few columns (a 66-channel bias) still spreads over many work-items.
constexpr int kRowsPerChunk = 64;
// First-stage work-items of a norm: a few thousand keep the single second-stage item short.
constexpr int64_t kMaxNormParts = 4096;

int chunks_of(int rows) { return (rows + kRowsPerChunk - 1) / kRowsPerChunk; }

}  // namespace

void column_sums(Context& ctx, const Tensor& out, const Tensor& in, int rows, int cols,
                 bool accumulate) {
  require(static_cast<int64_t>(rows) * cols == in.numel(),
          "column_sums: tensor '" + in.name + "' " + shape_string(in.shape) + " is not " +
              std::to_string(rows) + " x " + std::to_string(cols));
  require(out.numel() == cols, "column_sums: tensor '" + out.name + "' " + shape_string(out.shape) +
                                   " needs " + std::to_string(cols) + " elements");
  const int flag = accumulate ? 1 : 0;
  const size_t blocks = (size_t(cols) + 15) / 16;  // work-items per chunk, see reduce.cl
  if (rows <= kRowsPerChunk) {
    ctx.launch("reduce", "column_sums", Range::linear(blocks), out, in, rows, cols, kRowsPerChunk,
               flag);
    return;
  }
  const int chunks = chunks_of(rows);
  const Tensor partial = make_tensor(ctx, {chunks, cols}, "column_sums partials");
  ctx.launch("reduce", "column_sums", Range::linear(blocks * chunks), partial, in, rows, cols,
             kRowsPerChunk, 0);
  // OpenCL keeps `partial` alive until the queued kernels that use it have finished.
  ctx.launch("reduce", "column_sums", Range::linear(blocks), out, partial, chunks, cols, chunks,
             flag);
}

size_t l2_norm_scratch_size(int64_t n) {
  return static_cast<size_t>(std::clamp<int64_t>((n + 15) / 16, 1, kMaxNormParts));
}

void l2_norm(Context& ctx, const Tensor& out, const Tensor& in, const Tensor& scratch) {
  require(out.numel() == 1, "l2_norm: tensor '" + out.name + "' must have one element");
  const int parts = static_cast<int>(l2_norm_scratch_size(in.numel()));
  require(scratch.numel() >= parts, "l2_norm: scratch '" + scratch.name + "' has " +
                                        std::to_string(scratch.numel()) + " elements, needs " +
                                        std::to_string(parts));
  const int64_t n = in.numel();
  const int64_t per_item = ((n + parts - 1) / parts + 3) / 4 * 4;  // whole float4s per slice
  ctx.launch("reduce", "sum_squares_partials", Range::linear(parts), scratch, in, n, parts,
             per_item);
  ctx.launch("reduce", "sqrt_of_sum", Range::linear(1), out, scratch, parts);
}

}  // namespace coamd::ops
