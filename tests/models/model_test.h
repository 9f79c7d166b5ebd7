// Helpers for the model tests: parameters of a ParamStore as named double vectors (the references'
// form) and as one flat vector in the store's layout (for finite differences and uploads).
#pragma once

#include <algorithm>
#include <cmath>
#include <random>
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

// Coordinates of the store's layout to probe by finite differences: all of every entry up to
// `small` elements, and `sample` random ones of each larger entry (the wide input linears and the
// word table), so a model-sized reference stays fast to difference.
inline std::vector<int64_t> probe_indices(const ParamStore& store, int64_t small, int sample,
                                          uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<int64_t> indices;
  for (const auto& e : store.entries()) {
    const int64_t n = shape_numel(e.shape);
    if (n <= small) {
      for (int64_t j = 0; j < n; ++j) indices.push_back(int64_t(e.offset) + j);
      continue;
    }
    // Distinct coordinates: a repeated one would be perturbed and restored in the same probe.
    std::vector<int64_t> all(static_cast<size_t>(n));
    for (int64_t j = 0; j < n; ++j) all[j] = int64_t(e.offset) + j;
    std::shuffle(all.begin(), all.end(), rng);
    indices.insert(indices.end(), all.begin(), all.begin() + std::min<int64_t>(sample, n));
  }
  return indices;
}

// expect_gradient restricted to the (distinct) coordinates `indices` of x.
inline void expect_gradient_at(const std::function<double(const ref::Vec&)>& f, const ref::Vec& x,
                               const ref::Vec& analytic, const std::vector<int64_t>& indices,
                               double tol, const std::string& what) {
  ref::Vec sub(int64_t(indices.size())), sub_analytic(sub.size());
  for (size_t i = 0; i < indices.size(); ++i) sub[i] = x[indices[i]], sub_analytic[i] = analytic[indices[i]];
  ref::Vec probe = x;
  expect_gradient(
      [&](const ref::Vec& v) {
        for (size_t i = 0; i < indices.size(); ++i) probe[indices[i]] = v[i];
        return f(probe);
      },
      sub, sub_analytic, tol, what);
}

// Every parameter gradient of `store` (got, in the store's layout) against the reference's by name,
// NMSE <= bound. An in_proj.bias is compared as a whole: its key third has a true gradient of zero
// (softmax ignores a shift shared by all keys of a row), and its query third, sum_j dP_j (k_j -
// mean k), sees only differences of keys, so with few similar keys (short captions) it can be
// 1e-3 of the value third and hold rounding of that size; the key third must be small.
inline void expect_grads_match(const ParamStore& store, const ref::Vec& got,
                               const ref::NamedParams& want, double bound) {
  for (const auto& e : store.entries()) {
    const int64_t n = shape_numel(e.shape);
    const ref::Vec g = got.segment(e.offset, n);
    const auto it = want.find(e.name);
    ASSERT_TRUE(it != want.end()) << "no reference gradient for " << e.name;
    const ref::Vec& w = it->second;
    expect_nmse(g, w, bound, "gradient of " + e.name);
    if (e.name.find("in_proj.bias") == std::string::npos) continue;
    const int64_t W = n / 3;
    EXPECT_LE(g.segment(W, W).norm(), 1e-4 * w.norm() + 1e-7) << e.name << " (key third)";
  }
}

}  // namespace coamd::test
