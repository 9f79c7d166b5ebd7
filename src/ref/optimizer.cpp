#include "ref/optimizer.h"

#include <algorithm>
#include <cmath>

namespace coamd::ref {

void adamw_step(AdamWState& s, const Vec& grad, const train::AdamWConfig& c, double lr) {
  double scale = 1.0;
  if (c.max_grad_norm > 0) scale = std::min(1.0, c.max_grad_norm / (grad.norm() + 1e-6));
  const Vec g = grad * scale;
  ++s.steps;
  const double bc1 = 1 - std::pow(double(c.beta1), double(s.steps));
  const double bc2 = 1 - std::pow(double(c.beta2), double(s.steps));
  s.m = c.beta1 * s.m + (1 - double(c.beta1)) * g;
  s.v = c.beta2 * s.v + (1 - double(c.beta2)) * g.cwiseProduct(g);
  const Vec denom = (s.v / bc2).cwiseSqrt().array() + double(c.eps);
  s.param = s.param * (1 - lr * c.weight_decay) - (lr / bc1) * s.m.cwiseQuotient(denom);
}

Vec ema_update(const Vec& ema, const Vec& params, double decay) {
  return decay * ema + (1 - decay) * params;
}

}  // namespace coamd::ref
