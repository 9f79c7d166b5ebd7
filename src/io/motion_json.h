// A motion as JSON, with the settings that made it (for `--json` of generate and edit):
//   {"format": "coamd-motion", "version": 1, "skeleton": "smpl22", "fps": 20, "frames": T,
//    "joint_names": [...], "parents": [...], "settings": {...},
//    "joints": [[[x, y, z] x J] x T]}   metres, Y up, rounded to 0.01 mm
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "data/motion.h"
#include "data/skeleton.h"

namespace coamd::io {

// check_motion's errors for a bad motion; Status::invalid_argument when settings is not an object.
nlohmann::json motion_json(const data::Motion& motion, const data::Skeleton& skeleton,
                           const nlohmann::json& settings = nlohmann::json::object());

// motion_json on one line, written atomically.
void write_motion_json(const std::string& path, const data::Motion& motion, const data::Skeleton& skeleton,
                       const nlohmann::json& settings = nlohmann::json::object());

}  // namespace coamd::io
