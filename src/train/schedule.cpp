#include "train/schedule.h"

#include <algorithm>
#include <cmath>

namespace coamd::train {

float LrSchedule::at(int64_t step) const {
  if (step < warmup_steps)
    return static_cast<float>(double(base_lr) * double(step + 1) / double(warmup_steps + 1));
  switch (kind) {
    case constant:
      return base_lr;
    case multistep: {
      const auto passed =
          std::count_if(milestones.begin(), milestones.end(), [&](int m) { return step >= m; });
      return static_cast<float>(base_lr * std::pow(double(gamma), double(passed)));
    }
    case cosine: {
      const double span = std::max(1, total_steps - warmup_steps);
      const double progress = std::clamp(double(step - warmup_steps) / span, 0.0, 1.0);
      const double pi = std::acos(-1.0);
      return static_cast<float>(min_lr +
                                (base_lr - min_lr) * 0.5 * (1.0 + std::cos(pi * progress)));
    }
  }
  return base_lr;
}

}  // namespace coamd::train
