#include "ops/concat.h"

#include <string>

#include "ops/check.h"

namespace coamd::ops {
namespace {

Shape leading(const Tensor& t) { return Shape(t.shape.begin(), t.shape.end() - 1); }

// Checks that the parts tile `whole` along its last dimension, then moves each part's block:
// into whole (to_whole) or out of it.
void move_parts(Context& ctx, const char* op, const Tensor& whole, const std::vector<Tensor>& parts,
                bool to_whole) {
  require(whole.rank() >= 1, std::string(op) + ": tensor '" + whole.name + "' has rank 0");
  const int64_t width = whole.dim(-1);
  const int64_t rows = shape_numel(leading(whole));
  checked_int(op, whole.numel());
  int64_t total = 0;
  for (const Tensor& part : parts) {
    if (part.rank() != whole.rank() || leading(part) != leading(whole))
      fail(Status::invalid_argument, std::string(op) + ": tensor '" + part.name + "' " +
                                         shape_string(part.shape) +
                                         " differs from tensor '" + whole.name + "' " +
                                         shape_string(whole.shape) + " before the last dimension");
    total += part.dim(-1);
  }
  if (total != width)
    fail(Status::invalid_argument, std::string(op) + ": tensor '" + whole.name + "' " +
                                       shape_string(whole.shape) + " has " + std::to_string(width) +
                                       " features but its parts have " + std::to_string(total));
  int col = 0;
  for (const Tensor& part : parts) {
    const int cols = static_cast<int>(part.dim(-1));
    if (cols > 0 && rows > 0) {
      const Range range = Range::linear(rows);
      const int w = static_cast<int>(width), r = static_cast<int>(rows);
      if (to_whole)
        ctx.launch("concat", "concat_copy", range, whole, part, r, cols, w, col, cols, 0);
      else
        ctx.launch("concat", "concat_copy", range, part, whole, r, cols, cols, 0, w, col);
    }
    col += cols;
  }
}

}  // namespace

void concat_forward(Context& ctx, const Tensor& out, const std::vector<Tensor>& parts) {
  move_parts(ctx, "concat_forward", out, parts, true);
}

void concat_backward(Context& ctx, const std::vector<Tensor>& d_parts, const Tensor& d_out) {
  move_parts(ctx, "concat_backward", d_out, d_parts, false);
}

}  // namespace coamd::ops
