#include "ops/sinusoidal.h"

#include <algorithm>
#include <string>

#include "ops/check.h"

namespace coamd::ops {

void sinusoidal_positions(Context& ctx, const Tensor& out, int start) {
  require(out.rank() == 2, "sinusoidal_positions: tensor '" + out.name + "' has shape " +
                               shape_string(out.shape) + ", expected [L, D]");
  require(start >= 0, "sinusoidal_positions: start " + std::to_string(start) + " is negative");
  const int length = checked_int("sinusoidal_positions", out.shape[0]);
  checked_int("sinusoidal_positions", out.numel());
  checked_int("sinusoidal_positions", static_cast<int64_t>(start) + length);
  const int dim = static_cast<int>(out.shape[1]);
  ctx.launch("sinusoidal", "sinusoidal_positions", Range::grid(dim, length), out, length, dim,
             start);
}

void timestep_embedding(Context& ctx, const Tensor& out, const Tensor& t) {
  require(t.rank() == 1, "timestep_embedding: tensor '" + t.name + "' has shape " +
                             shape_string(t.shape) + ", expected [N]");
  require(out.rank() == 2, "timestep_embedding: tensor '" + out.name + "' has shape " +
                               shape_string(out.shape) + ", expected [N, dim]");
  require_shape(out, {t.shape[0], out.shape[1]}, "timestep_embedding");
  checked_int("timestep_embedding", out.numel());
  const int n = static_cast<int>(t.shape[0]), dim = static_cast<int>(out.shape[1]);
  // One work-item per 16 frequencies (the kernel's TIMESTEP_LANES); dim 1 has none but still
  // needs one to zero its column.
  const int groups = std::max(1, (dim / 2 + 15) / 16);
  ctx.launch("sinusoidal", "timestep_embedding", Range::grid(groups, n), out, t, n, dim);
}

}  // namespace coamd::ops
