// C++ RAII over the C API: a unique_ptr with the right deleter for every handle.
#pragma once

#include <memory>

#include "coamd/coamd.h"

namespace coamd_cpp {

struct ContextDeleter {
  void operator()(coamd_context* ctx) const { coamd_context_free(ctx); }
};
using ContextPtr = std::unique_ptr<coamd_context, ContextDeleter>;

struct ModelDeleter {
  void operator()(coamd_model* model) const { coamd_model_free(model); }
};
using ModelPtr = std::unique_ptr<coamd_model, ModelDeleter>;

struct MotionDeleter {
  void operator()(coamd_motion* motion) const { coamd_motion_free(motion); }
};
using MotionPtr = std::unique_ptr<coamd_motion, MotionDeleter>;

}  // namespace coamd_cpp
