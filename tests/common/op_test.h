// The op test harness (after ggml's test-backend-ops): device tensors surrounded by poisoned guard
// regions, fresh random inputs per run, NMSE comparison against the double references, and
// central finite differences for checking reference gradients.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "ref/ref.h"
#include "runtime/context.h"

namespace coamd::test {

// Sizes that straddle tile and vector edges.
inline const std::vector<int> kEdgeSizes = {1, 15, 16, 17, 63, 64, 65};

// One context for the whole test process (COAMD_DEVICE selects the device).
Context& ctx();

// A seed that differs per call and per run (gtest's --gtest_random_seed makes a run repeatable);
// printed on failure through SCOPED_TRACE by the callers.
uint64_t fresh_seed();

ref::Vec random_vec(int64_t n, uint64_t seed, double lo = -1.0, double hi = 1.0);
ref::Mat random_mat(int64_t rows, int64_t cols, uint64_t seed, double lo = -1.0, double hi = 1.0);

// Per-sample lengths from 0 to beyond T (ops clamp them to [0, T]); sample 0 always has every
// frame.
std::vector<int> random_lengths(int B, int T, uint64_t seed);

// A device tensor with kGuard poisoned elements on both sides. Everything starts as the poison
// (a NaN bit pattern), so an element a kernel fails to write reads back as NaN.
class Guarded {
 public:
  static constexpr size_t kGuard = 1024;
  Guarded(const Shape& shape, const std::string& name, DType dtype = DType::f32);
  const Tensor& tensor() const { return tensor_; }
  operator const Tensor&() const { return tensor_; }
  void set(const ref::Vec& values);
  void set(const ref::Mat& values);
  void set_i32(const std::vector<int32_t>& values);
  // Downloads the tensor and fails the test if any guard element changed.
  ref::Vec get() const;
  ref::Mat get_mat(int64_t rows, int64_t cols) const;
  std::vector<int32_t> get_i32() const;

 private:
  void expect_guards_intact(const std::vector<uint32_t>& raw) const;
  Tensor whole_;
  Tensor tensor_;
};

double nmse(const ref::Vec& got, const ref::Vec& want);

// Fails unless every element is finite and NMSE(got, want) <= bound.
void expect_nmse(const ref::Vec& got, const ref::Vec& want, double bound, const std::string& what);
inline void expect_nmse(const ref::Mat& got, const ref::Mat& want, double bound,
                        const std::string& what) {
  expect_nmse(ref::Vec(Eigen::Map<const ref::Vec>(got.data(), got.size())),
              ref::Vec(Eigen::Map<const ref::Vec>(want.data(), want.size())), bound, what);
}

// Central differences of f around x, in double.
ref::Vec numeric_gradient(const std::function<double(const ref::Vec&)>& f, const ref::Vec& x,
                          double h = 1e-6);
// Fails unless analytic matches the finite-difference gradient of f at x:
// |a - n| <= tol * (1 + max |n|) elementwise.
void expect_gradient(const std::function<double(const ref::Vec&)>& f, const ref::Vec& x,
                     const ref::Vec& analytic, double tol, const std::string& what);

inline ref::Vec flat(const ref::Mat& m) { return Eigen::Map<const ref::Vec>(m.data(), m.size()); }
inline ref::Mat as_mat(const ref::Vec& v, int64_t rows, int64_t cols) {
  return Eigen::Map<const ref::Mat>(v.data(), rows, cols);
}

}  // namespace coamd::test
