// BVH: the parser, forward kinematics of what it accepted, and the import (mapping, resampling,
// canonicalisation) with a joint map made from the file's own joints.
#include <cmath>

#include "data/bvh.h"
#include "fuzz_common.h"

using namespace coamd;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  data::Bvh bvh;
  if (!fuzz::accepts([&] { bvh = data::parse_bvh(fuzz::bytes_of(data, size), "fuzz.bvh"); })) return 0;
  fuzz::check(bvh.values.size() == static_cast<size_t>(bvh.frames) * bvh.channels, "values are frames x channels");
  const auto positions = data::bvh_positions(bvh);
  fuzz::check(positions.size() == static_cast<size_t>(bvh.frames) * bvh.joints.size() * 3, "positions per joint");
  const data::Skeleton& skeleton = data::smpl22();
  data::JointMap map;
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const auto& a = bvh.joints[j % bvh.joints.size()].name;
    const auto& b = bvh.joints[(j * 7) % bvh.joints.size()].name;
    map.sources.push_back(j % 3 ? std::vector<std::string>{a} : std::vector<std::string>{a, b});
  }
  data::BvhImportOptions options;
  options.canonicalize = size % 2 == 1;
  fuzz::accepts([&] {
    const auto motion = data::import_bvh(bvh, map, skeleton, options);
    fuzz::check(motion.frames >= 1 && motion.xyz.size() == static_cast<size_t>(motion.frames) * skeleton.num_joints() * 3,
                "an imported motion has frames x joints x 3 values");
    for (const float v : motion.xyz) fuzz::check(std::isfinite(v), "an imported motion is finite");
  });
  return 0;
}
