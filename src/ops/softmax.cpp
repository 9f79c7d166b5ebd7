#include "ops/softmax.h"

#include "ops/check.h"

namespace coamd::ops {
namespace {

int rows_of(const char* op, const Tensor& t, int cols) {
  require(cols > 0 && t.numel() % cols == 0,
          std::string(op) + ": tensor '" + t.name + "' " + shape_string(t.shape) +
              " is not a whole number of rows of " + std::to_string(cols));
  return checked_int(op, t.numel() / cols);
}

}  // namespace

void softmax_forward(Context& ctx, const Tensor& out, const Tensor& in, int cols) {
  const char* op = "softmax_forward";
  require_same_numel(op, out, in);
  const int rows = rows_of(op, in, cols);
  checked_int(op, in.numel());
  ctx.launch("softmax", "softmax_forward", Range::linear(rows), out, in, rows, cols);
}

void softmax_masked_forward(Context& ctx, const Tensor& out, const Tensor& in,
                            const Tensor& lengths, int cols, int rows_per_length) {
  const char* op = "softmax_masked_forward";
  require_same_numel(op, out, in);
  const int rows = rows_of(op, in, cols);
  checked_int(op, in.numel());
  require(rows_per_length > 0 && rows % rows_per_length == 0,
          std::string(op) + ": " + std::to_string(rows) +
              " rows are not a whole number of groups of " + std::to_string(rows_per_length));
  require(lengths.dtype == DType::i32,
          std::string(op) + ": lengths '" + lengths.name + "' must be int32");
  require_shape(lengths, {rows / rows_per_length}, op);
  ctx.launch("softmax", "softmax_masked_forward", Range::linear(rows), out, in, lengths, rows, cols,
             rows_per_length);
}

void softmax_backward(Context& ctx, const Tensor& d_in, const Tensor& d_out, const Tensor& out,
                      int cols) {
  const char* op = "softmax_backward";
  require_same_numel(op, d_in, out);
  require_same_numel(op, d_out, out);
  const int rows = rows_of(op, out, cols);
  checked_int(op, out.numel());
  ctx.launch("softmax", "softmax_backward", Range::linear(rows), d_in, d_out, out, rows, cols);
}

void softmax_dropout_backward(Context& ctx, const Tensor& d_in, const Tensor& d_kept,
                              const Tensor& out, const Tensor& kept, int cols) {
  const char* op = "softmax_dropout_backward";
  require_same_numel(op, d_in, out);
  require_same_numel(op, d_kept, out);
  require_same_numel(op, kept, out);
  const int rows = rows_of(op, out, cols);
  checked_int(op, out.numel());
  ctx.launch("softmax", "softmax_dropout_backward", Range::linear(rows), d_in, d_kept, out, kept,
             rows, cols);
}

}  // namespace coamd::ops
