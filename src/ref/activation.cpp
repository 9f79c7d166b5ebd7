#include "ref/activation.h"

#include <cmath>

namespace coamd::ref {
namespace {

constexpr double kGeluC = 0.7978845608028654;  // sqrt(2 / pi)

double value(ops::Activation a, double x, double slope) {
  switch (a) {
    case ops::Activation::relu: return x > 0 ? x : 0;
    case ops::Activation::leaky_relu: return x > 0 ? x : slope * x;
    case ops::Activation::gelu: return 0.5 * x * (1 + std::tanh(kGeluC * (x + 0.044715 * x * x * x)));
    case ops::Activation::silu: return x / (1 + std::exp(-x));
  }
  return 0;
}

double derivative(ops::Activation a, double x, double slope) {
  switch (a) {
    case ops::Activation::relu: return x > 0 ? 1 : 0;
    case ops::Activation::leaky_relu: return x > 0 ? 1 : slope;
    case ops::Activation::gelu: {
      const double t = std::tanh(kGeluC * (x + 0.044715 * x * x * x));
      return 0.5 * (1 + t) + 0.5 * x * kGeluC * (1 + 3 * 0.044715 * x * x) * (1 - t * t);
    }
    case ops::Activation::silu: {
      const double s = 1 / (1 + std::exp(-x));
      return s * (1 + x * (1 - s));
    }
  }
  return 0;
}

}  // namespace

Vec activation_forward(ops::Activation a, const Vec& in, double slope) {
  return in.unaryExpr([&](double x) { return value(a, x, slope); });
}

Vec activation_backward(ops::Activation a, const Vec& d_out, const Vec& in, double slope) {
  return d_out.cwiseProduct(in.unaryExpr([&](double x) { return derivative(a, x, slope); }));
}

}  // namespace coamd::ref
