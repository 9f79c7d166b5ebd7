// Helpers for the C API: run a body, turn any exception into a status and a thread-local message.
#pragma once

#include <cstring>
#include <exception>
#include <memory>
#include <mutex>
#include <new>
#include <string>
#include <type_traits>
#include <unordered_set>
#include <vector>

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

// The live handles of one kind (coamd_context, coamd_model, coamd_motion): registered when made,
// forgotten when freed, so that a call given a freed handle, or a pointer that never was one, is
// an error instead of a use after free. Looked up by address only, never dereferenced first, so
// this holds until a new handle of the same kind reuses the address.
template <class T>
class Handles {
 public:
  static T* adopt(std::unique_ptr<T> handle) {
    std::lock_guard<std::mutex> guard(lock());
    live_set().insert(handle.get());
    return handle.release();
  }
  // False when the handle is not live (freed already, or never made); then nothing happens.
  static bool forget(const T* handle) {
    std::lock_guard<std::mutex> guard(lock());
    return live_set().erase(handle) == 1;
  }
  // Forgets every live handle that `pick` selects and returns them.
  template <class Pick>
  static std::vector<T*> forget_if(Pick pick) {
    std::lock_guard<std::mutex> guard(lock());
    std::vector<T*> picked;
    for (auto it = live_set().begin(); it != live_set().end();) {
      if (pick(**it)) {
        picked.push_back(const_cast<T*>(*it));
        it = live_set().erase(it);
      } else {
        ++it;
      }
    }
    return picked;
  }
  static bool live(const T* handle) {
    std::lock_guard<std::mutex> guard(lock());
    return live_set().count(handle) == 1;
  }

 private:
  static std::mutex& lock() {
    static std::mutex m;
    return m;
  }
  static std::unordered_set<const T*>& live_set() {
    static std::unordered_set<const T*> set;
    return set;
  }
};

// `handle` as a reference: Status::invalid_argument when it is NULL or not a live handle.
template <class T>
T& live(T* handle, const std::string& what) {
  require_not_null(handle, what.c_str());
  if (!Handles<std::remove_const_t<T>>::live(handle))
    fail(Status::invalid_argument, what + " is not a live handle (freed already, or not made by coamd)");
  return *handle;
}

// The int a C caller stored in an enum argument or field. C allows any int there, but loading a
// value outside the enumerators' range as a C++ enum is undefined (UBSan's enum check caught
// options.ode = 7), so it is read as the bytes of an int.
template <class E>
int enum_value(const E& e) {
  static_assert(std::is_enum<E>::value && sizeof(E) == sizeof(int), "a C enum");
  int value;
  std::memcpy(&value, &e, sizeof value);
  return value;
}

// A C string argument that must be given and not blank.
std::string required_text(const char* text, const std::string& what);

}  // namespace coamd::capi
