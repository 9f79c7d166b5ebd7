// Helpers of the model tests: parameters of a ParamStore as one flat double vector (random, or
// read by name as the references take them), and float <-> double copies.
#pragma once

#include <cmath>
#include <vector>

#include "op_test.h"
#include "ref/params.h"
#include "runtime/tensor.h"

namespace coamd::test {

// Uniform parameters of Xavier-like scale (weights +-1.5/sqrt(fan_in), vectors +-0.3) so
// activations stay of order one; nothing is zero (unlike the models' inits), so every path
// carries gradient.
inline ref::Vec random_params(const ParamStore& store, uint64_t seed) {
  ref::Vec P = ref::Vec::Zero(int64_t(store.size()));
  for (size_t i = 0; i < store.entries().size(); ++i) {
    const auto& e = store.entries()[i];
    const double bound = e.shape.size() == 2 ? 1.5 / std::sqrt(double(e.shape[1])) : 0.3;
    P.segment(e.offset, shape_numel(e.shape)) = random_vec(shape_numel(e.shape), seed + i, -bound, bound);
  }
  return P;
}

// The store's layout applied to a flat vector, and back (names missing from the map stay zero).
inline ref::ParamMap as_map(const ParamStore& store, const ref::Vec& P) {
  ref::ParamMap m;
  for (const auto& e : store.entries()) m[e.name] = P.segment(e.offset, shape_numel(e.shape));
  return m;
}
inline ref::Vec as_flat(const ParamStore& store, const ref::ParamMap& m) {
  ref::Vec P = ref::Vec::Zero(int64_t(store.size()));
  for (const auto& e : store.entries()) {
    const auto it = m.find(e.name);
    if (it != m.end()) P.segment(e.offset, it->second.size()) = it->second;
  }
  return P;
}

inline std::vector<float> to_float(const ref::Vec& v) { return std::vector<float>(v.data(), v.data() + v.size()); }
inline ref::Vec to_vec(const std::vector<float>& v) {
  return Eigen::Map<const Eigen::VectorXf>(v.data(), int64_t(v.size())).cast<double>();
}

}  // namespace coamd::test
