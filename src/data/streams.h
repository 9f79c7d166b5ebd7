// The three input streams of the autoencoder and the recognizer (model-spec §1.5), host reference.
// A batch holds padded sequences x[b, t, j*3] (row-major [batch, frames, joints*3], usually in
// normalised space); frames t >= lengths[b] are padding, and every stream is zero there.
//   joint[t]  = x[t]
//   bone[t,j] = x[t,j] - x[t,bone_ref(j)]
//   motion[t] = x[t] - x[t-1] for 1 <= t < length; motion[0] = 0
#pragma once

#include <cstddef>
#include <vector>

#include "data/skeleton.h"

namespace coamd::data {

struct SequenceShape {
  int batch = 0;
  int frames = 0;
  int joints = 0;
  size_t size() const { return static_cast<size_t>(batch) * frames * joints * 3; }
};

struct Streams {
  std::vector<float> joint, bone, motion;  // each [batch, frames, joints*3]
};

// Checks that x and lengths match the shape, every length is in [0, frames] and bone_ref fits;
// Status::invalid_argument naming the stream otherwise.
Streams make_streams(const std::vector<float>& x, const std::vector<int>& lengths,
                     const SequenceShape& shape, const std::vector<int>& bone_ref);
inline Streams make_streams(const std::vector<float>& x, const std::vector<int>& lengths,
                            const SequenceShape& shape, const Skeleton& skeleton) {
  return make_streams(x, lengths, shape, skeleton.bone_ref);
}

// The inverse of the motion stream: x[t] = first[b] + sum_{1 <= s <= t} motion[s] (summed in
// double), zero in padding. first is [batch, joints*3] (frame 0 of each sequence).
std::vector<float> joints_from_motion(const std::vector<float>& motion, const std::vector<float>& first,
                                      const std::vector<int>& lengths, const SequenceShape& shape);

}  // namespace coamd::data
