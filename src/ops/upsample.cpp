#include "ops/upsample.h"

#include <string>

#include "ops/check.h"

namespace coamd::ops {
namespace {

// Checks small [B, T, C] against large [B, 2T, C]; returns C.
int check_shapes(const char* op, const Tensor& small, const Tensor& large) {
  require(small.rank() == 3, std::string(op) + ": tensor '" + small.name + "' has shape " +
                                 shape_string(small.shape) + ", expected [B, T, C]");
  require_shape(large, {small.shape[0], 2 * small.shape[1], small.shape[2]}, op);
  checked_int(op, large.numel());
  return static_cast<int>(small.shape[2]);
}

}  // namespace

void upsample2x_forward(Context& ctx, const Tensor& out, const Tensor& in) {
  const int channels = check_shapes("upsample2x_forward", in, out);
  const int rows = static_cast<int>(in.shape[0] * in.shape[1]);
  ctx.launch("upsample", "upsample2x_forward", Range::linear(rows), out, in, rows, channels);
}

void upsample2x_backward(Context& ctx, const Tensor& d_in, const Tensor& d_out) {
  const int channels = check_shapes("upsample2x_backward", d_in, d_out);
  const int rows = static_cast<int>(d_in.shape[0] * d_in.shape[1]);
  ctx.launch("upsample", "upsample2x_backward", Range::linear(rows), d_in, d_out, rows,
             channels);
}

}  // namespace coamd::ops
