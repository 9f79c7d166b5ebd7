#include "data/kmeans.h"

#include <algorithm>
#include <numeric>
#include <random>
#include <string>

#include "runtime/error.h"

namespace coamd::data {
namespace {

double squared_distance(const float* a, const float* b, int d) {
  double s = 0;
  for (int i = 0; i < d; ++i) {
    const double diff = static_cast<double>(a[i]) - b[i];
    s += diff * diff;
  }
  return s;
}

// k-means++: the first centre at random, each next one drawn with probability proportional to the
// squared distance to the nearest centre so far.
std::vector<float> initial_centres(const std::vector<float>& x, int n, int d, int k, std::mt19937_64& rng) {
  std::vector<float> c(static_cast<size_t>(k) * d);
  std::vector<double> nearest(n, 1e300);
  int pick = std::uniform_int_distribution<int>(0, n - 1)(rng);
  for (int j = 0; j < k; ++j) {
    std::copy_n(x.begin() + static_cast<size_t>(pick) * d, d, c.begin() + static_cast<size_t>(j) * d);
    double total = 0;
    for (int i = 0; i < n; ++i) {
      nearest[i] = std::min(nearest[i], squared_distance(&x[static_cast<size_t>(i) * d], &c[static_cast<size_t>(j) * d], d));
      total += nearest[i];
    }
    if (total <= 0) {  // every point sits on a centre: take the next points in order
      pick = (pick + 1) % n;
      continue;
    }
    double r = std::uniform_real_distribution<double>(0, total)(rng);
    pick = n - 1;
    for (int i = 0; i < n; ++i) {
      r -= nearest[i];
      if (r < 0) {
        pick = i;
        break;
      }
    }
  }
  return c;
}

}  // namespace

BalancedKMeans balanced_kmeans(const std::vector<float>& points, int n, int d, int k, uint64_t seed,
                               int max_iterations) {
  require(d >= 1 && n >= 1 && static_cast<size_t>(n) * d == points.size(),
          "balanced_kmeans: points hold " + std::to_string(points.size()) + " values, expected n*d = " +
              std::to_string(n) + "*" + std::to_string(d));
  require(k >= 1 && k <= n, "balanced_kmeans: need 1 <= k <= n, got k = " + std::to_string(k) +
                                ", n = " + std::to_string(n));
  std::mt19937_64 rng(seed);
  BalancedKMeans r;
  r.centres = initial_centres(points, n, d, k, rng);
  r.assignment.assign(n, -1);
  const int small = n / k, large_allowed = n % k;
  std::vector<std::pair<double, int64_t>> pairs(static_cast<size_t>(n) * k);
  std::vector<int> size(k);
  std::vector<int> next(n);
  for (r.iterations = 1; r.iterations <= max_iterations; ++r.iterations) {
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < k; ++j)
        pairs[static_cast<size_t>(i) * k + j] = {
            squared_distance(&points[static_cast<size_t>(i) * d], &r.centres[static_cast<size_t>(j) * d], d),
            static_cast<int64_t>(i) * k + j};
    std::sort(pairs.begin(), pairs.end());
    std::fill(size.begin(), size.end(), 0);
    std::fill(next.begin(), next.end(), -1);
    int large = 0, placed = 0;
    r.inertia = 0;
    for (const auto& [dist, id] : pairs) {
      const int i = static_cast<int>(id / k), j = static_cast<int>(id % k);
      if (next[i] >= 0) continue;
      if (size[j] == small + 1 || (size[j] == small && large == large_allowed)) continue;
      if (size[j] == small) ++large;
      ++size[j];
      next[i] = j;
      r.inertia += dist;
      if (++placed == n) break;
    }
    const bool changed = next != r.assignment;
    r.assignment = next;
    // New centres: the means of their points.
    std::vector<double> sum(static_cast<size_t>(k) * d, 0.0);
    for (int i = 0; i < n; ++i)
      for (int c = 0; c < d; ++c) sum[static_cast<size_t>(r.assignment[i]) * d + c] += points[static_cast<size_t>(i) * d + c];
    for (int j = 0; j < k; ++j)
      for (int c = 0; c < d; ++c)
        r.centres[static_cast<size_t>(j) * d + c] = static_cast<float>(sum[static_cast<size_t>(j) * d + c] / size[j]);
    if (!changed) break;
  }
  r.iterations = std::min(r.iterations, max_iterations);
  return r;
}

}  // namespace coamd::data
