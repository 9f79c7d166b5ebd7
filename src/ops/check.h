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

}  // namespace coamd::ops
