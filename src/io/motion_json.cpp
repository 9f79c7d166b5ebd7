#include "io/motion_json.h"

#include <cmath>

#include "io/atomic_file.h"
#include "runtime/error.h"

namespace coamd::io {

nlohmann::json motion_json(const data::Motion& motion, const data::Skeleton& skeleton, const nlohmann::json& settings) {
  data::check_motion(motion, skeleton, "motion_json");
  require(settings.is_object(), "motion_json: the settings must be a JSON object");
  nlohmann::json joints = nlohmann::json::array();
  for (int t = 0; t < motion.frames; ++t) {
    nlohmann::json frame = nlohmann::json::array();
    for (int j = 0; j < motion.joints; ++j) {
      const float* p = motion.at(t, j);
      // 0.01 mm is far below what a joint position means, and keeps the numbers short.
      auto round = [](float v) { return std::round(static_cast<double>(v) * 1e5) / 1e5; };
      frame.push_back({round(p[0]), round(p[1]), round(p[2])});
    }
    joints.push_back(std::move(frame));
  }
  return {{"format", "coamd-motion"},
          {"version", 1},
          {"skeleton", skeleton.name},
          {"fps", skeleton.fps},
          {"frames", motion.frames},
          {"joint_names", skeleton.joint_names},
          {"parents", skeleton.parents},
          {"settings", settings},
          {"joints", std::move(joints)}};
}

void write_motion_json(const std::string& path, const data::Motion& motion, const data::Skeleton& skeleton,
                       const nlohmann::json& settings) {
  write_file_atomic(path, motion_json(motion, skeleton, settings).dump() + "\n");
}

}  // namespace coamd::io
