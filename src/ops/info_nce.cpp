#include "ops/info_nce.h"

#include <string>

#include "ops/check.h"

namespace coamd::ops {
namespace {

int check_info_nce(const char* op, const Tensor& sim, const Tensor& exclude, float temperature) {
  require(sim.rank() == 2 && sim.dim(0) == sim.dim(1) && sim.dim(0) >= 1,
          std::string(op) + ": similarity '" + sim.name + "' " + shape_string(sim.shape) +
              " must be a non-empty square [N, N]");
  if (!exclude.empty()) require_shape(exclude, sim.shape, op);
  require(temperature > 0.0f,
          std::string(op) + ": temperature must be > 0, got " + std::to_string(temperature));
  return checked_int(op, sim.dim(0));
}

// The row and column logsumexps, [2N]: the first stage of forward and backward alike.
Tensor line_logsumexp(Context& ctx, const Tensor& sim, const Tensor& exclude, int n,
                      float inv_temp) {
  const Tensor lse = make_tensor(ctx, {2 * int64_t{n}}, "info_nce logsumexp");
  const int has_exclude = exclude.empty() ? 0 : 1;
  ctx.launch("info_nce", "info_nce_logsumexp", Range::linear(2 * size_t(n)), lse, sim,
             has_exclude ? exclude : sim, has_exclude, n, inv_temp);
  return lse;
}

}  // namespace

void info_nce_forward(Context& ctx, const Tensor& loss, const Tensor& sim, const Tensor& exclude,
                      float temperature) {
  const char* op = "info_nce_forward";
  const int n = check_info_nce(op, sim, exclude, temperature);
  require(loss.numel() == 1, std::string(op) + ": loss '" + loss.name + "' " +
                                 shape_string(loss.shape) + " must have one element");
  const float inv_temp = 1.0f / temperature;
  const Tensor lse = line_logsumexp(ctx, sim, exclude, n, inv_temp);
  ctx.launch("info_nce", "info_nce_finish", Range::linear(1), loss, lse, sim, n, inv_temp);
}

void info_nce_backward(Context& ctx, const Tensor& d_sim, const Tensor& sim, const Tensor& exclude,
                       float temperature, float grad_scale) {
  const char* op = "info_nce_backward";
  const int n = check_info_nce(op, sim, exclude, temperature);
  require_shape(d_sim, sim.shape, op);
  const float inv_temp = 1.0f / temperature;
  const Tensor lse = line_logsumexp(ctx, sim, exclude, n, inv_temp);
  const int has_exclude = exclude.empty() ? 0 : 1;
  ctx.launch("info_nce", "info_nce_backward", Range::grid(n, n), d_sim, sim,
             has_exclude ? exclude : sim, lse, has_exclude, n, inv_temp, grad_scale);
}

}  // namespace coamd::ops
