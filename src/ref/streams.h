#pragma once

#include <vector>

#include "ref/ref.h"

namespace coamd::ref {

// x flat [batch, frames, joints*3]; the semantics of ops::streams_forward.
struct StreamsRef {
  Vec bone, motion;
};
StreamsRef streams_forward(const Vec& x, const std::vector<int>& lengths,
                           const std::vector<int>& bone_ref, int batch, int frames);
// The gradient with respect to x of <d_bone, bone(x)> + <d_motion, motion(x)>.
Vec streams_backward(const Vec& d_bone, const Vec& d_motion, const std::vector<int>& lengths,
                     const std::vector<int>& bone_ref, int batch, int frames);

}  // namespace coamd::ref
