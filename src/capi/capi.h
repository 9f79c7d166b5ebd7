// Helpers for the C API: run a body, turn any exception into a status and a thread-local message.
#pragma once

#include <cstring>
#include <exception>
#include <memory>
#include <mutex>
#include <new>
#include <string>

#include "coamd/coamd.h"
#include "data/motion.h"
#include "generate/bundle.h"
#include "runtime/context.h"
#include "runtime/error.h"

// The handles. Every call on a context or a model of it holds the context's lock (coamd.h: thread
// safety), since a coamd::Context and its models are not safe to share between threads.
struct coamd_context {
  std::unique_ptr<coamd::Context> context;
  mutable std::mutex lock;
};
struct coamd_model {
  coamd_context* owner = nullptr;
  coamd::generate::LoadedModels loaded;
};
struct coamd_motion {
  coamd::data::Motion motion;  // checked with data::check_motion when made: SMPL-22, finite
};

namespace coamd::capi {

void set_last_error(const std::string& message);

template <class F>
coamd_status guarded(F&& body) noexcept {
  try {
    set_last_error("");
    body();
    return COAMD_OK;
  } catch (const Error& e) {
    set_last_error(e.what());
    return static_cast<coamd_status>(e.status());
  } catch (const std::bad_alloc&) {
    set_last_error("out of host memory");
    return COAMD_OUT_OF_MEMORY;
  } catch (const std::exception& e) {
    set_last_error(e.what());
    return COAMD_INTERNAL_ERROR;
  } catch (...) {
    set_last_error("unknown exception");
    return COAMD_INTERNAL_ERROR;
  }
}

// Copies text into buf as the C API promises: NUL-terminated, truncated to size.
void copy_string(const std::string& text, char* buf, size_t size, size_t* needed);

template <class T>
void require_not_null(const T* p, const char* what) {
  if (p == nullptr) fail(Status::invalid_argument, std::string(what) + " is NULL");
}

// A C string argument that must be given and not blank.
std::string required_text(const char* text, const std::string& what);

}  // namespace coamd::capi
