#include "data/streams.h"

#include <string>

#include "runtime/error.h"

namespace coamd::data {
namespace {

void check_batch(const char* what, size_t values, const std::vector<int>& lengths, const SequenceShape& shape) {
  require(shape.batch >= 0 && shape.frames >= 0 && shape.joints > 0,
          std::string(what) + ": the shape must have batch >= 0, frames >= 0, joints > 0");
  require(values == shape.size(), std::string(what) + ": the input holds " + std::to_string(values) +
                                      " values, the shape needs " + std::to_string(shape.size()));
  require(lengths.size() == static_cast<size_t>(shape.batch),
          std::string(what) + ": lengths has " + std::to_string(lengths.size()) + " entries for a batch of " +
              std::to_string(shape.batch));
  for (const int length : lengths)
    require(length >= 0 && length <= shape.frames,
            std::string(what) + ": length " + std::to_string(length) + " is outside [0, " +
                std::to_string(shape.frames) + "]");
}

}  // namespace

Streams make_streams(const std::vector<float>& x, const std::vector<int>& lengths, const SequenceShape& shape,
                     const std::vector<int>& bone_ref) {
  check_batch("make_streams(x)", x.size(), lengths, shape);
  const int J = shape.joints;
  require(bone_ref.size() == static_cast<size_t>(J), "make_streams: bone_ref has " +
                                                        std::to_string(bone_ref.size()) + " joints, x has " +
                                                        std::to_string(J));
  for (const int r : bone_ref) require(r >= 0 && r < J, "make_streams: bone_ref entry outside the skeleton");
  Streams s;
  s.joint.assign(x.size(), 0.0f);
  s.bone.assign(x.size(), 0.0f);
  s.motion.assign(x.size(), 0.0f);
  const size_t row = static_cast<size_t>(J) * 3;
  for (int b = 0; b < shape.batch; ++b) {
    for (int t = 0; t < lengths[b]; ++t) {
      const size_t base = (static_cast<size_t>(b) * shape.frames + t) * row;
      for (int j = 0; j < J; ++j)
        for (int c = 0; c < 3; ++c) {
          const size_t i = base + j * 3 + c;
          s.joint[i] = x[i];
          s.bone[i] = x[i] - x[base + bone_ref[j] * 3 + c];
          s.motion[i] = t == 0 ? 0.0f : x[i] - x[i - row];
        }
    }
  }
  return s;
}

std::vector<float> joints_from_motion(const std::vector<float>& motion, const std::vector<float>& first,
                                      const std::vector<int>& lengths, const SequenceShape& shape) {
  check_batch("joints_from_motion(motion)", motion.size(), lengths, shape);
  const size_t row = static_cast<size_t>(shape.joints) * 3;
  require(first.size() == shape.batch * row, "joints_from_motion: first must be [batch, joints*3]");
  std::vector<float> x(motion.size(), 0.0f);
  std::vector<double> sum(row);
  for (int b = 0; b < shape.batch; ++b) {
    for (size_t i = 0; i < row; ++i) sum[i] = first[b * row + i];
    for (int t = 0; t < lengths[b]; ++t) {
      const size_t base = (static_cast<size_t>(b) * shape.frames + t) * row;
      for (size_t i = 0; i < row; ++i) {
        if (t > 0) sum[i] += motion[base + i];
        x[base + i] = static_cast<float>(sum[i]);
      }
    }
  }
  return x;
}

}  // namespace coamd::data
