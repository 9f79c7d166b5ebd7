// The bone and motion streams of the autoencoder and the recognizer (model-spec §1.5) on the
// device. x is [batch, frames, joints*3] (normalised poses, padded), lengths int32 [batch],
// bone_ref int32 [joints] (data::Skeleton::bone_ref). The joint stream is x itself.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

// bone[t,j] = x[t,j] - x[t,ref(j)]; motion[t] = x[t] - x[t-1] (1 <= t < length), motion[0] = 0;
// both zero on padding frames (t >= length). Outputs are overwritten.
void streams_forward(Context& ctx, const Tensor& bone, const Tensor& motion, const Tensor& x,
                     const Tensor& lengths, const Tensor& bone_ref);

// d_x += (d bone / d x)^T d_bone + (d motion / d x)^T d_motion; an empty d_bone or d_motion
// skips that stream. d_x accumulates because the joint stream's gradient is already in it.
void streams_backward(Context& ctx, const Tensor& d_x, const Tensor& d_bone,
                      const Tensor& d_motion, const Tensor& lengths, const Tensor& bone_ref);

}  // namespace coamd::ops
