// Errors: every failure inside the library is a coamd::Error carrying a status and its context
// (file, tensor, OpenCL call and its error name, build log). Nothing in the library aborts.
#pragma once

#include <stdexcept>
#include <string>

#include "runtime/opencl.h"

namespace coamd {

// Mirrors coamd_status in include/coamd/coamd.h (the C API returns these values).
enum class Status : int {
  ok = 0,
  invalid_argument = 1,   // wrong shape, bad option, NaN in input
  io_error = 2,           // a file could not be read or written
  format_error = 3,       // a file is malformed
  device_not_found = 4,   // no OpenCL device matches
  opencl_error = 5,       // an OpenCL call failed
  build_error = 6,        // a kernel failed to compile (message carries the build log)
  out_of_memory = 7,      // device or host allocation failed
  numeric_error = 8,      // NaN or Inf where a finite value is required
  internal = 9,           // a bug: an invariant of the library did not hold
};

const char* status_name(Status status);

class Error : public std::runtime_error {
 public:
  Error(Status status, const std::string& message) : std::runtime_error(message), status_(status) {}
  Status status() const { return status_; }

 private:
  Status status_;
};

[[noreturn]] void fail(Status status, const std::string& message);

// Name of an OpenCL error code, e.g. "CL_OUT_OF_RESOURCES".
const char* cl_error_name(cl_int code);

// Throws when code != CL_SUCCESS: "<call> failed with <NAME> (<code>): <context>".
// Allocation failures map to Status::out_of_memory.
void check_cl(cl_int code, const char* call, const std::string& context = {});

// Throws Status::invalid_argument with the message when the condition is false.
inline void require(bool condition, const std::string& message) {
  if (!condition) fail(Status::invalid_argument, message);
}

}  // namespace coamd
