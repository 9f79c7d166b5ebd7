#include "blas/gemm_select.h"

#include <cstdlib>
#include <string>

namespace coamd {

const char* gemm_backend_name(GemmBackend backend) {
  return backend == GemmBackend::packed ? "packed" : "clblast";
}

GemmBackend select_gemm_backend(const Context& ctx) {
  const char* env = std::getenv("COAMD_GEMM");
  if (env != nullptr && *env != '\0') {
    const std::string v = env;
    if (v == "clblast") return GemmBackend::clblast;
    if (v == "packed") return GemmBackend::packed;
    fail(Status::invalid_argument, "COAMD_GEMM='" + v + "' is not one of clblast, packed");
  }
  return ctx.info().is_cpu() ? GemmBackend::packed : GemmBackend::clblast;
}

}  // namespace coamd
