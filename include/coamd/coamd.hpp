// C++ RAII over the C API: a unique_ptr with the right deleter for every handle.
#pragma once

#include <memory>

#include "coamd/coamd.h"

namespace coamd_cpp {

struct ContextDeleter {
  void operator()(coamd_context* ctx) const { coamd_context_free(ctx); }
};
using ContextPtr = std::unique_ptr<coamd_context, ContextDeleter>;

}  // namespace coamd_cpp
