// Argument checks shared by the op launchers: each failure names the op and the tensor.
#pragma once

#include <climits>
#include <string>

#include "runtime/error.h"
#include "runtime/tensor.h"

namespace coamd::ops {

inline void require_same_numel(const char* op, const Tensor& a, const Tensor& b) {
  if (a.numel() != b.numel())
    fail(Status::invalid_argument, std::string(op) + ": tensor '" + a.name + "' " +
                                       shape_string(a.shape) + " and tensor '" + b.name + "' " +
                                       shape_string(b.shape) + " differ in size");
}

// Kernels index with 32-bit ints.
inline int checked_int(const char* op, int64_t n) {
  if (n < 0 || n > INT_MAX)
    fail(Status::invalid_argument, std::string(op) + ": size " + std::to_string(n) +
                                       " exceeds the 32-bit index range of the kernels");
  return static_cast<int>(n);
}

// A view read as `rows` rows of `cols` elements, `stride` apart (a slice of a wider tensor): its
// buffer must hold them all, and the kernels' 32-bit indices must reach them.
inline void require_strided_rows(const char* op, const Tensor& t, int64_t rows, int64_t cols,
                                 int64_t stride) {
  const std::string what = std::string(op) + ": tensor '" + t.name + "' " + shape_string(t.shape);
  if (t.empty()) fail(Status::invalid_argument, what + " has no buffer");
  if (stride < cols)
    fail(Status::invalid_argument, what + ": row stride " + std::to_string(stride) +
                                       " is smaller than its rows of " + std::to_string(cols));
  const int64_t extent = rows > 0 ? (rows - 1) * stride + cols : 0;
  checked_int(op, extent);
  const size_t capacity = t.buffer.getInfo<CL_MEM_SIZE>() / 4;
  if (t.offset + static_cast<size_t>(extent) > capacity)
    fail(Status::invalid_argument, what + ": " + std::to_string(rows) + " rows of " +
                                       std::to_string(cols) + " at stride " +
                                       std::to_string(stride) + " run past its buffer");
}

}  // namespace coamd::ops
