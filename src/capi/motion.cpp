// C API: motions (host joint positions) and writing them as .npy, BVH and GIF.
#include <memory>

#include "capi/capi.h"
#include "data/motion_file.h"
#include "data/skeleton.h"
#include "generate/pipeline.h"

using namespace coamd;
using namespace coamd::capi;

namespace {

const coamd_motion& checked(const coamd_motion* motion) { return live(motion, "motion"); }

// One motion through the CLI's writer (generate/pipeline.h), so the files are the same: `format`
// picks which of its outputs `path` is.
void write_one(const coamd_motion* motion, const char* path, std::string generate::OutputPaths::*format,
               const char* caption) {
  const coamd_motion& m = checked(motion);
  generate::OutputPaths paths;
  paths.*format = required_text(path, "path");
  generate::write_motions(paths, {m.motion}, {caption ? caption : ""}, nlohmann::json::object());
}

}  // namespace

extern "C" {

coamd_status coamd_motion_init(const float* xyz, int frames, int joints, coamd_motion** out) {
  return guarded([&] {
    require_not_null(out, "out");
    *out = nullptr;
    require_not_null(xyz, "xyz");
    require(joints == COAMD_JOINTS, "joints is " + std::to_string(joints) + "; coamd's skeleton (SMPL-22) has " +
                                        std::to_string(COAMD_JOINTS));
    require(frames >= 1 && frames <= COAMD_MAX_MOTION_FRAMES,
            "frames is " + std::to_string(frames) + "; a motion has 1 to " + std::to_string(COAMD_MAX_MOTION_FRAMES));
    auto handle = std::make_unique<coamd_motion>();
    handle->motion.frames = frames;
    handle->motion.joints = joints;
    handle->motion.xyz.assign(xyz, xyz + size_t(frames) * joints * 3);
    data::check_motion(handle->motion, data::smpl22(), "coamd_motion_init");
    *out = Handles<coamd_motion>::adopt(std::move(handle));
  });
}

coamd_status coamd_motion_read(const char* path, const char* bvh_joint_map, coamd_motion** out) {
  return guarded([&] {
    require_not_null(out, "out");
    *out = nullptr;
    const std::string file = required_text(path, "path");
    auto handle = std::make_unique<coamd_motion>();
    handle->motion = data::read_motion_file(file, data::smpl22(), bvh_joint_map ? bvh_joint_map : "");
    require(handle->motion.frames <= COAMD_MAX_MOTION_FRAMES,
            "'" + file + "' has " + std::to_string(handle->motion.frames) + " frames, more than " +
                std::to_string(COAMD_MAX_MOTION_FRAMES));
    *out = Handles<coamd_motion>::adopt(std::move(handle));
  });
}

// A motion freed twice, or a pointer that is not one, is ignored (there is no status to return).
void coamd_motion_free(coamd_motion* motion) {
  if (Handles<coamd_motion>::forget(motion)) delete motion;
}

coamd_status coamd_motion_frames(const coamd_motion* motion, int* frames) {
  return guarded([&] {
    require_not_null(frames, "frames");
    *frames = checked(motion).motion.frames;
  });
}

coamd_status coamd_motion_data(const coamd_motion* motion, const float** xyz) {
  return guarded([&] {
    require_not_null(xyz, "xyz");
    *xyz = checked(motion).motion.xyz.data();
  });
}

coamd_status coamd_motion_copy(const coamd_motion* motion, float* buf, size_t count, size_t* needed) {
  return guarded([&] {
    const auto& values = checked(motion).motion.xyz;
    if (needed != nullptr) *needed = values.size();
    if (buf == nullptr && count == 0 && needed != nullptr) return;
    require_not_null(buf, "buf");
    require(count >= values.size(), "buf holds " + std::to_string(count) + " floats; the motion has " +
                                        std::to_string(values.size()));
    std::copy(values.begin(), values.end(), buf);
  });
}

coamd_status coamd_motion_write_npy(const coamd_motion* motion, const char* path) {
  return guarded([&] { write_one(motion, path, &generate::OutputPaths::npy, nullptr); });
}

coamd_status coamd_motion_write_bvh(const coamd_motion* motion, const char* path) {
  return guarded([&] { write_one(motion, path, &generate::OutputPaths::bvh, nullptr); });
}

coamd_status coamd_motion_write_gif(const coamd_motion* motion, const char* path, const char* caption) {
  return guarded([&] { write_one(motion, path, &generate::OutputPaths::gif, caption); });
}

}  // extern "C"
