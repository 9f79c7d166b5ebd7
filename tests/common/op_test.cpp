#include "op_test.h"

#include <cmath>
#include <cstring>
#include <memory>
#include <random>

namespace coamd::test {
namespace {
constexpr uint32_t kPoison = 0x7fa5a5a5u;  // a quiet NaN with a recognisable payload
}

Context& ctx() {
  static std::unique_ptr<Context> context = std::make_unique<Context>();
  return *context;
}

uint64_t fresh_seed() {
  static uint64_t counter = 0;
  const uint64_t base = static_cast<uint64_t>(::testing::UnitTest::GetInstance()->random_seed());
  return base * 0x9E3779B97F4A7C15ull + (++counter) * 0xBF58476D1CE4E5B9ull + 12345;
}

std::vector<int> random_lengths(int B, int T, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<int> lengths(B, T);
  for (int b = 1; b < B; ++b) lengths[b] = int(rng() % (T + 3));
  return lengths;
}

ref::Vec random_vec(int64_t n, uint64_t seed, double lo, double hi) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> dist(lo, hi);
  ref::Vec v(n);
  for (int64_t i = 0; i < n; ++i) v[i] = static_cast<float>(dist(rng));  // representable in float
  return v;
}

ref::Mat random_mat(int64_t rows, int64_t cols, uint64_t seed, double lo, double hi) {
  return as_mat(random_vec(rows * cols, seed, lo, hi), rows, cols);
}

Guarded::Guarded(const Shape& shape, const std::string& name, DType dtype) {
  const int64_t n = shape_numel(shape);
  whole_ = make_tensor(ctx(), {static_cast<int64_t>(n + 2 * kGuard)}, name + " (guarded)", dtype);
  std::vector<int32_t> poison(static_cast<size_t>(whole_.numel()), static_cast<int32_t>(kPoison));
  upload(ctx(), whole_, poison);
  tensor_ = whole_.view(kGuard, shape, name);
  tensor_.dtype = dtype;
}

void Guarded::set(const ref::Vec& values) {
  std::vector<float> host(values.size());
  for (int64_t i = 0; i < values.size(); ++i) host[i] = static_cast<float>(values[i]);
  upload(ctx(), tensor_, host);
}

void Guarded::set(const ref::Mat& values) { set(flat(values)); }

void Guarded::set_i32(const std::vector<int32_t>& values) { upload(ctx(), tensor_, values); }

void Guarded::expect_guards_intact(const std::vector<uint32_t>& raw) const {
  const size_t n = static_cast<size_t>(tensor_.numel());
  size_t damaged = 0, first = 0;
  for (size_t i = 0; i < raw.size(); ++i) {
    const bool guard = i < kGuard || i >= kGuard + n;
    if (guard && raw[i] != kPoison && damaged++ == 0) first = i;
  }
  EXPECT_EQ(damaged, 0u) << "tensor '" << tensor_.name << "': " << damaged
                         << " guard elements overwritten, first at offset "
                         << static_cast<long long>(first) - static_cast<long long>(kGuard);
}

ref::Vec Guarded::get() const {
  auto raw_i = download_i32(ctx(), whole_);
  std::vector<uint32_t> raw(raw_i.begin(), raw_i.end());
  expect_guards_intact(raw);
  ref::Vec v(tensor_.numel());
  for (int64_t i = 0; i < v.size(); ++i) {
    float f;
    std::memcpy(&f, &raw[kGuard + i], 4);
    v[i] = f;
  }
  return v;
}

ref::Mat Guarded::get_mat(int64_t rows, int64_t cols) const { return as_mat(get(), rows, cols); }

std::vector<int32_t> Guarded::get_i32() const {
  auto raw_i = download_i32(ctx(), whole_);
  std::vector<uint32_t> raw(raw_i.begin(), raw_i.end());
  expect_guards_intact(raw);
  return std::vector<int32_t>(raw_i.begin() + kGuard, raw_i.begin() + kGuard + tensor_.numel());
}

double nmse(const ref::Vec& got, const ref::Vec& want) {
  const double err = (got - want).squaredNorm();
  const double norm = want.squaredNorm();
  return norm > 0 ? err / norm : err;
}

void expect_nmse(const ref::Vec& got, const ref::Vec& want, double bound, const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  int64_t non_finite = 0, first = -1;
  for (int64_t i = 0; i < got.size(); ++i)
    if (!std::isfinite(got[i]) && non_finite++ == 0) first = i;
  EXPECT_EQ(non_finite, 0) << what << ": " << non_finite
                           << " elements are NaN/Inf (unwritten or overflowed), first at " << first;
  const double e = nmse(got, want);
  EXPECT_LE(e, bound) << what << ": NMSE " << e << " exceeds " << bound;
}

ref::Vec numeric_gradient(const std::function<double(const ref::Vec&)>& f, const ref::Vec& x,
                          double h) {
  ref::Vec g(x.size());
  ref::Vec probe = x;
  for (int64_t i = 0; i < x.size(); ++i) {
    probe[i] = x[i] + h;
    const double up = f(probe);
    probe[i] = x[i] - h;
    const double down = f(probe);
    probe[i] = x[i];
    g[i] = (up - down) / (2 * h);
  }
  return g;
}

void expect_gradient(const std::function<double(const ref::Vec&)>& f, const ref::Vec& x,
                     const ref::Vec& analytic, double tol, const std::string& what) {
  ASSERT_EQ(analytic.size(), x.size()) << what;
  const ref::Vec numeric = numeric_gradient(f, x);
  const double scale = 1.0 + numeric.cwiseAbs().maxCoeff();
  int64_t worst = 0;
  double worst_err = 0;
  for (int64_t i = 0; i < x.size(); ++i) {
    const double e = std::abs(analytic[i] - numeric[i]);
    if (e > worst_err) worst_err = e, worst = i;
  }
  EXPECT_LE(worst_err, tol * scale) << what << ": analytic " << analytic[worst] << " vs numeric "
                                    << numeric[worst] << " at element " << worst;
}

}  // namespace coamd::test
