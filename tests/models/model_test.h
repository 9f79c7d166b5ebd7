// Helpers for the model tests: parameters of a ParamStore as named double vectors (the references'
// form) and as one flat vector in the store's layout (for finite differences and uploads).
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "op_test.h"
#include "ref/encoder_layer.h"

namespace coamd::test {

// Weights U(+-1.5/sqrt(fan_in)), LN weights 1 +- 0.3, other vectors U(+-0.3): activations stay of
// order one and every path carries gradient.
inline ref::NamedParams random_named_params(const ParamStore& store, uint64_t seed) {
  ref::NamedParams P;
  for (size_t i = 0; i < store.entries().size(); ++i) {
    const auto& e = store.entries()[i];
    const int64_t n = shape_numel(e.shape);
    const bool ln_weight = e.name.find("norm") != std::string::npos &&
                           e.name.size() > 6 && e.name.compare(e.name.size() - 6, 6, "weight") == 0;
    if (e.shape.size() == 2) {
      const double bound = 1.5 / std::sqrt(double(e.shape[1]));
      P[e.name] = random_vec(n, seed + i, -bound, bound);
    } else {
      P[e.name] = random_vec(n, seed + i, -0.3, 0.3);
      if (ln_weight) P[e.name].array() += 1.0;
    }
  }
  return P;
}

inline ref::Vec pack_params(const ParamStore& store, const ref::NamedParams& P) {
  ref::Vec v = ref::Vec::Zero(int64_t(store.size()));
  for (const auto& e : store.entries()) {
    const auto it = P.find(e.name);
    if (it != P.end()) v.segment(e.offset, it->second.size()) = it->second;
  }
  return v;
}

// `base` supplies the entries the store does not hold (e.g. a frozen table).
inline ref::NamedParams unpack_params(const ParamStore& store, const ref::Vec& v,
                                      ref::NamedParams base = {}) {
  for (const auto& e : store.entries())
    base[e.name] = v.segment(e.offset, shape_numel(e.shape));
  return base;
}

inline std::vector<float> to_floats(const ref::Vec& v) {
  return std::vector<float>(v.data(), v.data() + v.size());
}

inline ref::Vec to_doubles(const std::vector<float>& v) {
  return Eigen::Map<const Eigen::VectorXf>(v.data(), int64_t(v.size())).cast<double>();
}

}  // namespace coamd::test
