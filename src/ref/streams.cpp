#include "ref/streams.h"

namespace coamd::ref {

StreamsRef streams_forward(const Vec& x, const std::vector<int>& lengths,
                           const std::vector<int>& bone_ref, int batch, int frames) {
  const int joints = static_cast<int>(bone_ref.size()), width = joints * 3;
  StreamsRef s{Vec::Zero(x.size()), Vec::Zero(x.size())};
  for (int b = 0; b < batch; ++b)
    for (int t = 0; t < lengths[b]; ++t) {
      const int64_t row = (static_cast<int64_t>(b) * frames + t) * width;
      for (int j = 0; j < joints; ++j)
        for (int c = 0; c < 3; ++c) {
          const int64_t i = row + j * 3 + c;
          s.bone[i] = x[i] - x[row + bone_ref[j] * 3 + c];
          if (t > 0) s.motion[i] = x[i] - x[i - width];
        }
    }
  return s;
}

// Scatters each output's gradient onto the inputs it was formed from.
Vec streams_backward(const Vec& d_bone, const Vec& d_motion, const std::vector<int>& lengths,
                     const std::vector<int>& bone_ref, int batch, int frames) {
  const int joints = static_cast<int>(bone_ref.size()), width = joints * 3;
  Vec d_x = Vec::Zero(d_bone.size());
  for (int b = 0; b < batch; ++b)
    for (int t = 0; t < lengths[b]; ++t) {
      const int64_t row = (static_cast<int64_t>(b) * frames + t) * width;
      for (int j = 0; j < joints; ++j)
        for (int c = 0; c < 3; ++c) {
          const int64_t i = row + j * 3 + c;
          d_x[i] += d_bone[i];
          d_x[row + bone_ref[j] * 3 + c] -= d_bone[i];
          if (t > 0) {
            d_x[i] += d_motion[i];
            d_x[i - width] -= d_motion[i];
          }
        }
    }
  return d_x;
}

}  // namespace coamd::ref
