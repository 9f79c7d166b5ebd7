// A quick check of the core ops (activations, GEMM, linear, conv1d, layernorm, softmax, dropout)
// on one device against the double references, on random inputs, for users to confirm that a new
// device or driver computes correctly (`coamd selftest`). The full proof is the test suite.
#pragma once

#include <ostream>

#include "runtime/context.h"

namespace coamd::ops {

// Prints one line per op (name, shape, NMSE, bound, pass/fail); true when every op passes.
bool selftest(Context& ctx, std::ostream& out);

}  // namespace coamd::ops
