// Learning-rate schedules, evaluated on the host once per step.
#pragma once

#include <cstdint>
#include <vector>

namespace coamd::train {

// Warm-up: lr = base_lr * (step + 1) / (warmup_steps + 1) for step < warmup_steps. After it:
// constant base_lr; multistep: base_lr * gamma^(number of milestones <= step), milestones being
// absolute step indices; cosine: from base_lr at the end of the warm-up to min_lr at total_steps
// (and min_lr after).
struct LrSchedule {
  float base_lr = 0.0f;
  int warmup_steps = 0;
  enum Kind { constant, multistep, cosine } kind = constant;
  std::vector<int> milestones;
  float gamma = 0.1f;
  int total_steps = 0;
  float min_lr = 0.0f;

  float at(int64_t step) const;
};

}  // namespace coamd::train
