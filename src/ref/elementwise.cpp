#include "ref/elementwise.h"

namespace coamd::ref {

Vec add_forward(const Vec& a, const Vec& b) { return a + b; }

Vec mul_forward(const Vec& a, const Vec& b) { return a.cwiseProduct(b); }

std::pair<Vec, Vec> mul_backward(const Vec& d_out, const Vec& a, const Vec& b) {
  return {d_out.cwiseProduct(b), d_out.cwiseProduct(a)};
}

Vec scale_forward(const Vec& in, double alpha) { return alpha * in; }

Vec axpy(const Vec& y, const Vec& x, double alpha) { return y + alpha * x; }

}  // namespace coamd::ref
