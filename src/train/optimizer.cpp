#include "train/optimizer.h"

#include <cmath>
#include <string>

#include "ops/check.h"
#include "ops/reduce.h"

namespace coamd::train {
namespace {

void check_config(const AdamWConfig& c) {
  require(c.beta1 >= 0.0f && c.beta1 < 1.0f && c.beta2 >= 0.0f && c.beta2 < 1.0f,
          "AdamW: betas must lie in [0, 1), got " + std::to_string(c.beta1) + ", " +
              std::to_string(c.beta2));
  require(c.eps > 0.0f, "AdamW: eps must be > 0, got " + std::to_string(c.eps));
  require(c.weight_decay >= 0.0f && c.max_grad_norm >= 0.0f,
          "AdamW: weight_decay and max_grad_norm must be >= 0");
}

}  // namespace

void grad_norm(Context& ctx, const ParamStore& store, const Tensor& out_norm) {
  require(store.allocated(), "grad_norm: the parameter store is not allocated");
  const Tensor grads = store.flat_grads();
  const Tensor scratch =
      make_tensor(ctx, {int64_t(ops::l2_norm_scratch_size(grads.numel()))}, "grad_norm partials");
  ops::l2_norm(ctx, out_norm, grads, scratch);
}

AdamW::AdamW(Context& ctx, ParamStore& store, AdamWConfig config) : store_(store), config_(config) {
  check_config(config_);
  require(store.allocated(), "AdamW: the parameter store is not allocated");
  const Shape flat = store.flat_params().shape;
  ops::checked_int("AdamW", store.flat_params().numel());
  m_ = make_tensor(ctx, flat, "adamw m");
  v_ = make_tensor(ctx, flat, "adamw v");
  fill(ctx, m_, 0.0f);
  fill(ctx, v_, 0.0f);
  norm_ = make_tensor(ctx, {1}, "grad norm");
  fill(ctx, norm_, 0.0f);
  scratch_ = make_tensor(ctx, {int64_t(ops::l2_norm_scratch_size(flat[0]))}, "grad norm partials");
}

void AdamW::set_state(int64_t steps) {
  require(steps >= 0, "AdamW::set_state: negative step count " + std::to_string(steps));
  steps_ = steps;
}

void AdamW::step(Context& ctx, float lr) {
  require(std::isfinite(lr) && lr >= 0.0f, "AdamW::step: learning rate must be finite and >= 0");
  const Tensor params = store_.flat_params(), grads = store_.flat_grads();
  const int n = static_cast<int>(params.numel());
  const int clip = config_.max_grad_norm > 0.0f ? 1 : 0;
  if (clip) ops::l2_norm(ctx, norm_, grads, scratch_);
  ++steps_;
  // Bias corrections in double on the host: beta^t underflows gracefully for long runs.
  const double t = static_cast<double>(steps_);
  const double bc1 = 1.0 - std::pow(double(config_.beta1), t);
  const double bc2 = 1.0 - std::pow(double(config_.beta2), t);
  const float decay_factor = static_cast<float>(1.0 - double(lr) * config_.weight_decay);
  const float step_size = static_cast<float>(lr / bc1);
  const float bc2_sqrt = static_cast<float>(std::sqrt(bc2));
  ctx.launch("adamw", "adamw_step", Range::linear(n), params, grads, m_, v_, norm_, n, clip,
             config_.max_grad_norm, config_.beta1, config_.beta2, config_.eps, decay_factor,
             step_size, bc2_sqrt);
}

void ema_update(Context& ctx, const Tensor& ema, const Tensor& params, float decay) {
  ops::require_same_numel("ema_update", ema, params);
  require(decay >= 0.0f && decay <= 1.0f,
          "ema_update: decay must lie in [0, 1], got " + std::to_string(decay));
  const int n = ops::checked_int("ema_update", params.numel());
  ctx.launch("adamw", "ema_update", Range::linear(n), ema, params, n, decay);
}

}  // namespace coamd::train
