// The OpenCL sources of kernels/, embedded at build time by cmake/EmbedKernels.cmake.
#pragma once

#include <string>

namespace coamd {

struct KernelSource {
  const char* file;  // e.g. "activation.cl"
  const char* text;
};

const KernelSource* kernel_sources_begin();
const KernelSource* kernel_sources_end();

// The text of kernels/<file>, or nullptr.
inline const char* find_kernel_source(const std::string& file) {
  for (auto* s = kernel_sources_begin(); s != kernel_sources_end(); ++s)
    if (file == s->file) return s->text;
  return nullptr;
}

}  // namespace coamd
