// The one place that includes the OpenCL C++ bindings, so every file sees the same configuration
// (target and minimum versions are set by CMake; exceptions are off: errors are checked by hand).
#pragma once

#include <CL/opencl.hpp>
