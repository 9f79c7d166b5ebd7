// C API: devices and contexts.
#include <memory>
#include <sstream>

#include "capi/capi.h"
#include "ops/selftest.h"
#include "runtime/context.h"

namespace coamd::capi {

namespace {
thread_local std::string last_error;
}

void set_last_error(const std::string& message) { last_error = message; }

void copy_string(const std::string& text, char* buf, size_t size, size_t* needed) {
  if (needed != nullptr) *needed = text.size() + 1;
  if (buf == nullptr || size == 0) return;
  const size_t n = std::min(size - 1, text.size());
  std::memcpy(buf, text.data(), n);
  buf[n] = '\0';
}

std::string required_text(const char* text, const std::string& what) {
  require_not_null(text, what.c_str());
  const std::string s(text);
  require(s.find_first_not_of(" \t\r\n") != std::string::npos, what + " is empty");
  return s;
}

}  // namespace coamd::capi

using namespace coamd;
using namespace coamd::capi;

extern "C" {

const char* coamd_status_name(coamd_status status) {
  return coamd::status_name(static_cast<Status>(status));
}

const char* coamd_last_error(void) { return last_error.c_str(); }

const char* coamd_version(void) { return COAMD_PROJECT_VERSION; }

coamd_status coamd_device_count(int* count) {
  return guarded([&] {
    require_not_null(count, "count");
    *count = static_cast<int>(list_devices().size());
  });
}

coamd_status coamd_device_describe(int index, char* buf, size_t size, size_t* needed) {
  return guarded([&] {
    const auto devices = list_devices();
    if (index < 0 || index >= static_cast<int>(devices.size()))
      fail(Status::device_not_found, "no device with index " + std::to_string(index) +
                                         ". Devices:\n" + describe_devices(devices));
    copy_string(describe_devices({devices[index]}), buf, size, needed);
  });
}

coamd_status coamd_context_init(const char* device, coamd_context** out) {
  return guarded([&] {
    require_not_null(out, "out");
    *out = nullptr;
    auto handle = std::make_unique<coamd_context>();
    handle->context = std::make_unique<Context>(ContextOptions{device ? device : "", false});
    *out = Handles<coamd_context>::adopt(std::move(handle));
  });
}

// A context freed twice, or a pointer that is not one, is ignored (there is no status to return).
// Models still live on it are freed first, so a live model's context is always live.
void coamd_context_free(coamd_context* ctx) {
  if (!Handles<coamd_context>::forget(ctx)) return;
  for (coamd_model* model : Handles<coamd_model>::forget_if([&](const coamd_model& m) { return m.owner == ctx; })) {
    std::lock_guard<std::mutex> lock(ctx->lock);
    delete model;
  }
  delete ctx;
}

coamd_status coamd_context_device_name(const coamd_context* ctx, char* buf, size_t size,
                                       size_t* needed) {
  return guarded([&] {
    std::lock_guard<std::mutex> lock(live(ctx, "ctx").lock);
    copy_string(ctx->context->info().name, buf, size, needed);
  });
}

coamd_status coamd_context_selftest(coamd_context* ctx, int* passed) {
  return guarded([&] {
    live(ctx, "ctx");
    require_not_null(passed, "passed");
    std::lock_guard<std::mutex> lock(ctx->lock);
    std::ostringstream log;
    *passed = ops::selftest(*ctx->context, log) ? 1 : 0;
  });
}

}  // extern "C"
