// Helpers for the C API: run a body, turn any exception into a status and a thread-local message.
#pragma once

#include <cstring>
#include <exception>
#include <new>
#include <string>

#include "coamd/coamd.h"
#include "runtime/error.h"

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

}  // namespace coamd::capi
