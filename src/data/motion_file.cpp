#include "data/motion_file.h"

#include "data/npy.h"
#include "runtime/error.h"

namespace coamd::data {
namespace {

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

}  // namespace

JointMap bvh_joint_map(const Bvh& bvh, const std::string& bvh_path, const std::string& map_path,
                       const Skeleton& skeleton) {
  if (!map_path.empty()) return read_joint_map(map_path, skeleton);
  JointMap map = own_joint_map(bvh, skeleton);
  require(!map.sources.empty(), bvh_path + ": the joints are not named as coamd's " + skeleton.name +
                                    " joints (a file coamd wrote); give a joint map (e.g. data/bandai.map)");
  return map;
}

Motion read_motion_file(const std::string& path, const Skeleton& skeleton, const std::string& bvh_map) {
  Motion motion;
  if (ends_with(path, ".bvh")) {
    const Bvh bvh = read_bvh(path);
    BvhImportOptions options;
    options.fps = skeleton.fps;
    options.floor = !bvh_map.empty();
    motion = import_bvh(bvh, bvh_joint_map(bvh, path, bvh_map, skeleton), skeleton, options);
  } else if (ends_with(path, ".npy")) {
    auto array = read_npy<float>(path);
    const auto& shape = array.shape;
    require(shape.size() == 3 && shape[1] == skeleton.num_joints() && shape[2] == 3,
            path + ": expected joint positions of shape (T, " + std::to_string(skeleton.num_joints()) +
                ", 3), found " + std::to_string(shape.size()) + " dimensions" +
                (shape.size() >= 2 ? " with " + std::to_string(shape[1]) + " joints" : std::string()));
    motion = {static_cast<int>(shape[0]), static_cast<int>(shape[1]), std::move(array.data)};
  } else {
    fail(Status::invalid_argument, path + ": expected a .npy or .bvh motion file");
  }
  check_motion(motion, skeleton, path);
  return motion;
}

}  // namespace coamd::data
