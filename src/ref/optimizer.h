#pragma once

#include <cstdint>

#include "ref/ref.h"
#include "train/optimizer.h"

namespace coamd::ref {

struct AdamWState {
  Vec param, m, v;
  int64_t steps = 0;
};

// One AdamW step in double, with clipping by the L2 norm of `grad` when max_grad_norm > 0.
void adamw_step(AdamWState& state, const Vec& grad, const train::AdamWConfig& config, double lr);

Vec ema_update(const Vec& ema, const Vec& params, double decay);

}  // namespace coamd::ref
