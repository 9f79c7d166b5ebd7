// Fixed sinusoidal embeddings. They have no trainable inputs, hence no backward: the positional
// table is added to activations (its gradient stops there) and the timestep embedding feeds a
// Linear whose input needs no gradient.
#pragma once

#include "runtime/context.h"

namespace coamd::ops {

// out [L, D]: pe[p, 2i] = sin(q / 10000^(2i / D)), pe[p, 2i + 1] = cos(the same), q = start + p
// (model-spec §3; an odd D ends with a sine channel).
void sinusoidal_positions(Context& ctx, const Tensor& out, int start = 0);

// out [N, dim] = [cos(t f_i), sin(t f_i)] with half = dim / 2 frequencies f_i =
// exp(-ln(10000) i / half), t [N] used directly (model-spec §4); an odd dim's last column is 0.
void timestep_embedding(Context& ctx, const Tensor& out, const Tensor& t);

}  // namespace coamd::ops
