#include "data/motion.h"

#include <algorithm>
#include <cmath>

#include "data/skeleton.h"
#include "runtime/error.h"

namespace coamd::data {

void check_motion(const Motion& motion, const Skeleton& skeleton, const std::string& what, bool finite) {
  require(motion.joints == skeleton.num_joints() &&
              motion.xyz.size() == static_cast<size_t>(std::max(motion.frames, 0)) * motion.joints * 3,
          what + ": the motion has " + std::to_string(motion.joints) + " joints and " +
              std::to_string(motion.xyz.size()) + " values, the " + skeleton.name + " skeleton has " +
              std::to_string(skeleton.num_joints()) + " joints");
  require(motion.frames > 0, what + ": the motion has no frames");
  if (!finite) return;
  for (size_t i = 0; i < motion.xyz.size(); ++i)
    if (!std::isfinite(motion.xyz[i])) {
      const size_t joint = i / 3 % motion.joints;
      fail(Status::numeric_error, what + ": frame " + std::to_string(i / 3 / motion.joints) + ", joint " +
                                      std::to_string(joint) + " (" + skeleton.joint_names[joint] +
                                      ") is not finite");
    }
}

}  // namespace coamd::data
