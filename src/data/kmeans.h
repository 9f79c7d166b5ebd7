// Balanced k-means: k clusters of sizes floor(n/k) or ceil(n/k) (exactly n mod k of the larger).
// Each assignment step is a greedy pass over all (point, centre) pairs by increasing squared
// distance: a point takes the nearest centre that still has room, and a centre may grow past
// floor(n/k) only while fewer than n mod k centres have. Centres start from k-means++ seeded with
// `seed`; ties break by index, so results are deterministic.
#pragma once

#include <cstdint>
#include <vector>

namespace coamd::data {

struct BalancedKMeans {
  std::vector<int> assignment;  // [n] cluster of each point
  std::vector<float> centres;   // [k, d]
  int iterations = 0;           // assignment passes run
  double inertia = 0;           // sum of squared distances to the assigned centres
};

// points: [n, d] row-major. Status::invalid_argument unless 1 <= k <= n and d >= 1.
BalancedKMeans balanced_kmeans(const std::vector<float>& points, int n, int d, int k, uint64_t seed,
                               int max_iterations = 50);

}  // namespace coamd::data
