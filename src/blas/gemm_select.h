// Which GEMM implementation serves a device: the packed register-blocked kernel on CPU devices
// (on PoCL it runs 10-20x faster than untuned CLBlast, see benchmarks/bench_gemm.cpp), CLBlast on
// everything else (GPUs, where its tuned kernels are the better choice).
#pragma once

#include "runtime/context.h"

namespace coamd {

enum class GemmBackend { clblast, packed };

const char* gemm_backend_name(GemmBackend backend);

// COAMD_GEMM=clblast|packed overrides the choice (any other value is Status::invalid_argument).
GemmBackend select_gemm_backend(const Context& ctx);

}  // namespace coamd
