#include "ops/streams.h"

#include <string>

#include "ops/check.h"

namespace coamd::ops {
namespace {

struct Sizes {
  int batch, frames, joints;
};

// Validates x, lengths and bone_ref against each other and returns the sizes.
Sizes check_streams(const char* op, const Tensor& x, const Tensor& lengths, const Tensor& bone_ref) {
  const std::string name(op);
  require(x.rank() == 3 && x.dim(2) % 3 == 0,
          name + ": tensor '" + x.name + "' " + shape_string(x.shape) +
              " must be [batch, frames, joints*3]");
  const Sizes s{checked_int(op, x.dim(0)), checked_int(op, x.dim(1)),
                checked_int(op, x.dim(2) / 3)};
  require(lengths.dtype == DType::i32 && lengths.shape == Shape{s.batch},
          name + ": tensor '" + lengths.name + "' must be int32 [" + std::to_string(s.batch) + "]");
  require(bone_ref.dtype == DType::i32 && bone_ref.shape == Shape{s.joints},
          name + ": tensor '" + bone_ref.name + "' must be int32 [" + std::to_string(s.joints) + "]");
  checked_int(op, x.numel());
  return s;
}

}  // namespace

void streams_forward(Context& ctx, const Tensor& bone, const Tensor& motion, const Tensor& x,
                     const Tensor& lengths, const Tensor& bone_ref) {
  const Sizes s = check_streams("streams_forward", x, lengths, bone_ref);
  require_shape(bone, x.shape, "streams_forward");
  require_shape(motion, x.shape, "streams_forward");
  // One work-item per frame (kernels/streams.cl).
  ctx.launch("streams", "streams_forward", Range::linear(s.batch * s.frames), bone, motion, x,
             lengths, bone_ref, s.batch, s.frames, s.joints);
}

void streams_backward(Context& ctx, const Tensor& d_x, const Tensor& d_bone,
                      const Tensor& d_motion, const Tensor& lengths, const Tensor& bone_ref) {
  const Sizes s = check_streams("streams_backward", d_x, lengths, bone_ref);
  if (d_bone.empty() && d_motion.empty()) return;
  if (!d_bone.empty()) require_shape(d_bone, d_x.shape, "streams_backward");
  if (!d_motion.empty()) require_shape(d_motion, d_x.shape, "streams_backward");
  // A skipped stream still needs a valid buffer argument; the kernel never reads it.
  const Tensor& bone_arg = d_bone.empty() ? d_motion : d_bone;
  const Tensor& motion_arg = d_motion.empty() ? d_bone : d_motion;
  ctx.launch("streams", "streams_backward", Range::linear(s.batch * s.frames), d_x, bone_arg,
             motion_arg, lengths, bone_ref, s.batch, s.frames, s.joints, d_bone.empty() ? 0 : 1,
             d_motion.empty() ? 0 : 1);
}

}  // namespace coamd::ops
