// The BVH joint-map text format, onto both skeletons.
#include "data/bvh.h"
#include "fuzz_common.h"

using namespace coamd;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = fuzz::bytes_of(data, size);
  for (const data::Skeleton* skeleton : {&data::smpl22(), &data::kit21()}) {
    data::JointMap map;
    if (!fuzz::accepts([&] { map = data::parse_joint_map(text, "fuzz.map", *skeleton); })) continue;
    fuzz::check(map.sources.size() == static_cast<size_t>(skeleton->num_joints()), "one entry per joint");
    for (const auto& s : map.sources) fuzz::check(s.size() == 1 || s.size() == 2, "one or two rig joints");
  }
  return 0;
}
