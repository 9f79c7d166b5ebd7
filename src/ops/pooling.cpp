#include "ops/pooling.h"

#include "ops/check.h"

namespace coamd::ops {
namespace {

struct Dims {
  int B, T, C;
  // See kernels/pooling.cl: the forward has one work-item per (sample, block of 16 channels),
  // the backward one per frame.
  Range blocks() const { return Range::linear(size_t(B) * ((C + 15) / 16)); }
  Range frames() const { return Range::linear(size_t(B) * T); }
};

Dims check(const char* op, const Tensor& frames, const Tensor& pooled, const Tensor& lengths) {
  require(frames.rank() == 3, std::string(op) + ": tensor '" + frames.name + "' " +
                                  shape_string(frames.shape) + " must be [B, T, C]");
  checked_int(op, frames.numel());
  const Dims d{static_cast<int>(frames.dim(0)), static_cast<int>(frames.dim(1)),
               static_cast<int>(frames.dim(2))};
  require_shape(pooled, {d.B, d.C}, op);
  require(lengths.dtype == DType::i32,
          std::string(op) + ": lengths '" + lengths.name + "' must be int32");
  require_shape(lengths, {d.B}, op);
  return d;
}

}  // namespace

void masked_mean_forward(Context& ctx, const Tensor& out, const Tensor& in, const Tensor& lengths) {
  const Dims d = check("masked_mean_forward", in, out, lengths);
  ctx.launch("pooling", "masked_mean_forward", d.blocks(), out, in, lengths, d.B,
             d.T, d.C);
}

void masked_mean_backward(Context& ctx, const Tensor& d_in, const Tensor& d_out,
                          const Tensor& lengths) {
  const Dims d = check("masked_mean_backward", d_in, d_out, lengths);
  ctx.launch("pooling", "masked_mean_backward", d.frames(), d_in, d_out, lengths,
             d.B, d.T, d.C);
}

}  // namespace coamd::ops
