// The learned-feature metrics (eval/metrics.h) against values computed by hand on constructed
// embeddings, against brute-force double references on random ones (full argsorts, the
// eigenvalues of the non-symmetric S1 S2), and against the statistics of known distributions.
#include "eval/metrics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <random>
#include <set>

#include "expect_error.h"
#include "op_test.h"
#include "ops/philox.h"

namespace coamd::eval {
namespace {

using test::expect_error;
using test::fresh_seed;

Features gaussian_rows(int n, int d, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  Features x(n, d);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < d; ++j) x(i, j) = normal(rng);
  return x;
}

Features column(std::initializer_list<double> values) {
  Features x(values.size(), 1);
  int i = 0;
  for (double v : values) x(i++, 0) = v;
  return x;
}

// A random symmetric positive definite matrix.
Eigen::MatrixXd random_spd(int d, uint64_t seed) {
  const Features a = gaussian_rows(d, d, seed);
  return a * a.transpose() / d + 0.1 * Eigen::MatrixXd::Identity(d, d);
}

TEST(Metrics, MatchingScoresByHand) {
  // Batch of 3 (1-D): text 0 is nearest its motion (rank 0); text 1 (own distance 5) is nearer
  // motion 2 (2); text 2 (own distance 8) is nearer motion 1 (5). The 4th pair is a partial batch
  // and is dropped.
  const Features text = column({0, 10, 20, 7}), motion = column({1, 15, 12, 7});
  const MatchingScores s = matching_scores(text, motion, 3);
  EXPECT_EQ(s.samples, 3);
  EXPECT_NEAR(s.r_precision[0], 1.0 / 3, 1e-15);
  EXPECT_NEAR(s.r_precision[1], 1.0, 1e-15);
  EXPECT_NEAR(s.r_precision[2], 1.0, 1e-15);
  EXPECT_NEAR(s.mm_dist, (1.0 + 5 + 8) / 3, 1e-13);
}

TEST(Metrics, TiesScoreChanceNotAHit) {
  // Identical motions (a collapsed generator): every distance ties, so top-k = k / 32 exactly.
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const Features text = gaussian_rows(64, 8, seed);
  const Features same = Features::Ones(64, 8);
  const MatchingScores s = matching_scores(text, same);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(s.r_precision[k], (k + 1) / 32.0, 1e-15) << k;
  // By hand, batch of 4 (1-D): text 0 ties its own motion (distance 1) with motion 1, so it
  // counts 1/2 towards top-1; text 1 (own distance 101) has motions 0 and 2 nearer (99, 50);
  // texts 2 and 3 are nearest their own.
  const MatchingScores h = matching_scores(column({0, 100, 200, 300}), column({1, -1, 150, 305}), 4);
  EXPECT_NEAR(h.r_precision[0], (0.5 + 0 + 1 + 1) / 4, 1e-15);
  EXPECT_NEAR(h.r_precision[1], (1 + 0 + 1 + 1) / 4.0, 1e-15);
  EXPECT_NEAR(h.r_precision[2], 1.0, 1e-15);
}

TEST(Metrics, PerfectEvaluatorScoresOne) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const Features motion = gaussian_rows(32 * 5, 16, seed);
  const Features text = motion + 1e-3 * gaussian_rows(32 * 5, 16, seed + 1);
  const MatchingScores s = matching_scores(text, motion);
  EXPECT_EQ(s.samples, 160);
  for (double r : s.r_precision) EXPECT_EQ(r, 1.0);
  EXPECT_LT(s.mm_dist, 1e-2);
  EXPECT_EQ(matching_scores(motion, motion).mm_dist, 0.0);
}

TEST(Metrics, ShuffledPairingScoresChance) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  // Independent text and motion: the true pair's rank is uniform over 0..31, so top-k = k / 32.
  // 6400 samples: a standard error of 0.0022 on top-1; the bounds are 4.5 of them.
  const int n = 32 * 200;
  const MatchingScores s = matching_scores(gaussian_rows(n, 8, seed), gaussian_rows(n, 8, seed + 1));
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(s.r_precision[k], (k + 1) / 32.0, 0.01 + 0.004 * k) << k;
  // MM-Dist of independent N(0, I_8) points: E||a - b|| = 2 Gamma(4.5) / Gamma(4) = 3.8776.
  EXPECT_NEAR(s.mm_dist, 2 * std::tgamma(4.5) / std::tgamma(4.0), 0.06);
}

TEST(Metrics, MatchingScoresMatchBruteForceArgsort) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int n = 3 * 32 + 7, d = 12, batch = 32;
  const Features text = gaussian_rows(n, d, seed), motion = gaussian_rows(n, d, seed + 1) + 0.8 * text;
  std::array<double, 3> hits{};
  double own = 0;
  for (int first = 0; first + batch <= n; first += batch)
    for (int i = first; i < first + batch; ++i) {
      std::vector<std::pair<double, int>> row;
      for (int j = first; j < first + batch; ++j)
        row.push_back({(text.row(i) - motion.row(j)).norm(), j});
      std::sort(row.begin(), row.end());
      const int position = static_cast<int>(
          std::find_if(row.begin(), row.end(), [&](const auto& p) { return p.second == i; }) -
          row.begin());
      for (int k = 0; k < 3; ++k) hits[k] += position <= k;
      own += (text.row(i) - motion.row(i)).norm();
    }
  const MatchingScores s = matching_scores(text, motion, batch);
  ASSERT_EQ(s.samples, 96);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(s.r_precision[k], hits[k] / 96, 1e-15);
  EXPECT_NEAR(s.mm_dist, own / 96, 1e-12);
  EXPECT_GT(s.r_precision[0], 0.1);  // the pairing carries signal, so the ranks are not all alike
}

TEST(Metrics, FidOfIdenticalSetsIsZero) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const Features x = gaussian_rows(200, 32, seed);
  EXPECT_NEAR(fid(x, x), 0.0, 1e-9);
  // Fewer samples than dimensions: a singular covariance, still 0.
  const Features few = gaussian_rows(10, 32, seed + 1);
  EXPECT_NEAR(fid(few, few), 0.0, 1e-9);
  // A shift only moves the means: FID = ||c||^2.
  Eigen::RowVectorXd c = gaussian_rows(1, 32, seed + 2).row(0);
  EXPECT_NEAR(fid(x, x.rowwise() + c), c.squaredNorm(), 1e-8 * (1 + c.squaredNorm()));
}

TEST(Metrics, FrechetDistanceClosedFormOfCommutingCovariances) {
  // S1 = Q diag(a) Q^T, S2 = Q diag(b) Q^T commute: FD = ||m1 - m2||^2 + sum (sqrt a - sqrt b)^2.
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int d = 20;
  const Eigen::MatrixXd q = Eigen::HouseholderQR<Eigen::MatrixXd>(gaussian_rows(d, d, seed)).householderQ();
  const Eigen::VectorXd a = test::random_vec(d, seed + 1, 0.1, 4.0), b = test::random_vec(d, seed + 2, 0.0, 4.0);
  const GaussianFit g1{test::random_vec(d, seed + 3), q * a.asDiagonal() * q.transpose()};
  const GaussianFit g2{test::random_vec(d, seed + 4), q * b.asDiagonal() * q.transpose()};
  const double want = (g1.mean - g2.mean).squaredNorm() + (a.cwiseSqrt() - b.cwiseSqrt()).squaredNorm();
  EXPECT_NEAR(frechet_distance(g1, g2), want, 1e-10 * want);
  EXPECT_NEAR(frechet_distance(g2, g1), want, 1e-10 * want);
  EXPECT_NEAR(frechet_distance(g1, g1), 0.0, 1e-10);
}

TEST(Metrics, FrechetDistanceMatchesEigenvaluesOfTheProduct) {
  // Non-commuting covariances: tr((S1 S2)^(1/2)) from the (real, positive) eigenvalues of the
  // non-symmetric product, by Eigen's general solver.
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  for (int d : {1, 2, 17, 64}) {
    const GaussianFit g1{test::random_vec(d, seed + d), random_spd(d, seed + d + 1)};
    const GaussianFit g2{test::random_vec(d, seed + d + 2), random_spd(d, seed + d + 3)};
    const Eigen::VectorXcd lambda = Eigen::EigenSolver<Eigen::MatrixXd>(g1.cov * g2.cov).eigenvalues();
    double trace_sqrt = 0;
    for (const auto& l : lambda) trace_sqrt += std::sqrt(l).real();
    const double want = (g1.mean - g2.mean).squaredNorm() + g1.cov.trace() + g2.cov.trace() - 2 * trace_sqrt;
    EXPECT_NEAR(frechet_distance(g1, g2), want, 1e-9 * (1 + want)) << "d=" << d;
    EXPECT_NEAR(frechet_distance(g2, g1), want, 1e-9 * (1 + want)) << "d=" << d;
  }
}

TEST(Metrics, FidOfSamplesApproachesTheGaussiansDistance) {
  // N(0, I_4) against N((1, 0, 0, 0), diag(4, 1, 1, 1)): FD = 1 + (2 - 1)^2 = 2.
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  // 100,000 samples: a standard deviation of ~0.025 on the estimate.
  const int n = 100000;
  const Features real = gaussian_rows(n, 4, seed);
  Features gen = gaussian_rows(n, 4, seed + 1);
  gen.col(0) = gen.col(0) * 2.0 + Eigen::VectorXd::Ones(n);
  EXPECT_NEAR(fid(real, gen), 2.0, 0.1);
  const GaussianFit fit = fit_gaussian(gen);
  EXPECT_NEAR(fit.mean[0], 1.0, 0.05);
  EXPECT_NEAR(fit.cov(0, 0), 4.0, 0.2);
}

TEST(Metrics, DrawPairsWithoutReplacementAndBySeed) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const IndexPairs p = draw_pairs(400, 300, seed);
  ASSERT_EQ(p.first.size(), 300u);
  ASSERT_EQ(p.second.size(), 300u);
  for (const auto* list : {&p.first, &p.second}) {
    EXPECT_EQ(std::set<int>(list->begin(), list->end()).size(), 300u);
    for (int i : *list) ASSERT_TRUE(i >= 0 && i < 400) << i;
  }
  EXPECT_NE(p.first, p.second);
  EXPECT_EQ(draw_pairs(400, 300, seed).first, p.first);
  EXPECT_NE(draw_pairs(400, 300, seed + 1).first, p.first);
  // All of n: a permutation.
  const IndexPairs all = draw_pairs(5, 5, seed);
  EXPECT_EQ(std::set<int>(all.first.begin(), all.first.end()).size(), 5u);
  EXPECT_EQ(diversity_pairs(300), 100);
  EXPECT_EQ(diversity_pairs(301), 300);
  EXPECT_EQ(diversity_pairs(100), 100);
  EXPECT_EQ(diversity_pairs(7), 7);
}

TEST(Metrics, DiversityIsTheMeanDistanceOfItsPairs) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const Features x = gaussian_rows(500, 16, seed);
  const IndexPairs p = draw_pairs(500, 300, seed + 1);
  double want = 0;
  for (int k = 0; k < 300; ++k) want += (x.row(p.first[k]) - x.row(p.second[k])).norm();
  EXPECT_NEAR(diversity(x, 300, seed + 1), want / 300, 1e-12);
  EXPECT_NEAR(diversity(3.0 * x, 300, seed + 1), 3 * want / 300, 1e-11);
  // Identical samples have no diversity.
  EXPECT_EQ(diversity(Features::Ones(400, 8), 300, seed), 0.0);
}

TEST(Metrics, DiversityOfEvenlySpacedPoints) {
  // Points 0 .. n-1 on a line; both indices are uniform and independent, so
  // E|i - j| = (n^2 - 1) / (3 n). Averaged over 200 seeds (60,000 pairs): standard error ~1.
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int n = 1000;
  Features x(n, 1);
  for (int i = 0; i < n; ++i) x(i, 0) = i;
  double mean = 0;
  for (int s = 0; s < 200; ++s) mean += diversity(x, 300, seed + s) / 200;
  EXPECT_NEAR(mean, (double(n) * n - 1) / (3.0 * n), 5.0);
}

TEST(Metrics, MultiModalityMeasuresSpreadWithinPrompts) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int prompts = 4, per_prompt = 30, d = 8;
  // Prompts far apart, generations of one prompt identical: no multimodality.
  Features same(prompts * per_prompt, d);
  for (int p = 0; p < prompts; ++p)
    same.middleRows(p * per_prompt, per_prompt).rowwise() = 100.0 * gaussian_rows(1, d, seed + p).row(0);
  EXPECT_EQ(multimodality(same, per_prompt, 10, seed), 0.0);
  // Brute force: each prompt's own pairs from its derived seed.
  const Features x = same + gaussian_rows(prompts * per_prompt, d, seed + 9);
  double want = 0;
  for (int p = 0; p < prompts; ++p) {
    const IndexPairs pairs = draw_pairs(per_prompt, 10, ops::philox::derive_seed(seed, p));
    for (int k = 0; k < 10; ++k)
      want += (x.row(p * per_prompt + pairs.first[k]) - x.row(p * per_prompt + pairs.second[k])).norm();
  }
  EXPECT_NEAR(multimodality(x, per_prompt, 10, seed), want / (prompts * 10), 1e-12);
}

TEST(Metrics, ClipScoreIsTheMeanCosine) {
  const Features text = (Features(4, 2) << 1, 0, 0, 2, 3, 3, 1, 1).finished();
  const Features motion = (Features(4, 2) << 5, 0, 0, -1, 1, 1, 1, 0).finished();
  // cosines 1, -1, 1, 1/sqrt(2)
  EXPECT_NEAR(clip_score(text, motion), (1 - 1 + 1 + std::sqrt(0.5)) / 4, 1e-15);
  const uint64_t seed = fresh_seed();
  const Features x = gaussian_rows(50, 16, seed);
  EXPECT_NEAR(clip_score(x, 2.5 * x), 1.0, 1e-14);
  EXPECT_NEAR(clip_score(x, -x), -1.0, 1e-14);
}

TEST(Metrics, MeanAndConfidenceInterval) {
  // Population std of 1, 2, 3, 4 is sqrt(1.25): 1.96 * sqrt(1.25) / 2.
  const MeanInterval m = mean_ci95({1, 2, 3, 4});
  EXPECT_EQ(m.n, 4);
  EXPECT_NEAR(m.mean, 2.5, 1e-15);
  EXPECT_NEAR(m.ci95, 1.96 * std::sqrt(1.25) / 2, 1e-15);
  const MeanInterval one = mean_ci95({0.7});
  EXPECT_NEAR(one.mean, 0.7, 1e-15);
  EXPECT_EQ(one.ci95, 0.0);
  // 20 repetitions of a constant have no spread.
  EXPECT_EQ(mean_ci95(std::vector<double>(20, 0.25)).ci95, 0.0);
}

TEST(Metrics, GenerationScoresComposeTheMetrics) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int n = 100, d = 12;
  const Features text = gaussian_rows(n, d, seed), real = gaussian_rows(n, d, seed + 1);
  const Features motion = text + 0.7 * gaussian_rows(n, d, seed + 2);
  const GenerationScores s = generation_scores(text, motion, real, 32, seed);
  const std::vector<int> order = draw_pairs(n, n, seed).first;
  Features t(n, d), m(n, d);
  for (int i = 0; i < n; ++i) t.row(i) = text.row(order[i]), m.row(i) = motion.row(order[i]);
  const MatchingScores want = matching_scores(t, m, 32);
  EXPECT_EQ(s.matching.samples, 96);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(s.matching.r_precision[k], want.r_precision[k]);
  EXPECT_EQ(s.matching.mm_dist, want.mm_dist);
  EXPECT_EQ(s.fid, fid(real, motion));
  EXPECT_EQ(s.diversity, diversity(motion, 100, ops::philox::derive_seed(seed, 1)));
  EXPECT_EQ(s.clip_score, clip_score(text, motion));
  // The shuffle changes which pairs share a batch, not the pairing.
  EXPECT_NE(generation_scores(text, motion, real, 32, seed + 1).matching.mm_dist, want.mm_dist);
  EXPECT_NEAR(generation_scores(text, real, real, 32, seed).fid, 0.0, 1e-9);
}

TEST(Metrics, SummaryAndMarkdownTable) {
  // Two repetitions 0.1 apart on every score: mean in the middle, 1.96 * 0.05 / sqrt(2) = 0.069.
  std::vector<GenerationScores> reps(2);
  for (int r = 0; r < 2; ++r) {
    reps[r].matching.r_precision = {0.5 + 0.1 * r, 0.7 + 0.1 * r, 0.8 + 0.1 * r};
    reps[r].matching.mm_dist = 3 + 0.1 * r;
    reps[r].fid = 0.2 + 0.1 * r;
    reps[r].diversity = 9 + 0.1 * r;
    reps[r].clip_score = 0.6 + 0.1 * r;
  }
  const ScoreSummary s = summarise(reps);
  EXPECT_NEAR(s.r_precision[0].mean, 0.55, 1e-15);
  EXPECT_NEAR(s.r_precision[2].mean, 0.85, 1e-15);
  EXPECT_NEAR(s.fid.mean, 0.25, 1e-15);
  EXPECT_NEAR(s.diversity.ci95, 1.96 * 0.05 / std::sqrt(2.0), 1e-12);
  EXPECT_EQ(s.mm_dist.n, 2);
  const std::string table = markdown_table({{"Real", s}});
  EXPECT_EQ(table,
            "| | R-precision top-1 | top-2 | top-3 | FID | MM-Dist | Diversity | CLIP-score |\n"
            "|---|---|---|---|---|---|---|---|\n"
            "| Real | 0.550 ± 0.069 | 0.750 ± 0.069 | 0.850 ± 0.069 | 0.250 ± 0.069 | 3.050 ± 0.069 |"
            " 9.050 ± 0.069 | 0.650 ± 0.069 |\n");
}

TEST(Metrics, BadInputsAreClearErrors) {
  const Features a = gaussian_rows(40, 4, 1), b = gaussian_rows(40, 5, 2);
  Features nan = a;
  nan(3, 2) = std::nan("");
  expect_error([&] { matching_scores(a, b); }, Status::invalid_argument, {"matching_scores", "[40, 5]"});
  expect_error([&] { matching_scores(a.topRows(31), a.topRows(31)); }, Status::invalid_argument,
               {"full batch of 32", "31"});
  expect_error([&] { matching_scores(nan, a); }, Status::invalid_argument, {"text", "non-finite"});
  expect_error([&] { fid(a, b); }, Status::invalid_argument, {"fid", "width"});
  expect_error([&] { fid(a.topRows(1), a); }, Status::invalid_argument, {"at least 2"});
  expect_error([&] { fid(a, nan); }, Status::invalid_argument, {"non-finite"});
  expect_error([&] { diversity(a, 41, 0); }, Status::invalid_argument, {"41 pairs", "40"});
  expect_error([&] { multimodality(a, 30, 10, 0); }, Status::invalid_argument, {"groups of 30"});
  expect_error([&] { multimodality(a, 4, 5, 0); }, Status::invalid_argument, {"5 pairs"});
  expect_error([&] { clip_score(Features::Zero(2, 3), Features::Ones(2, 3)); },
               Status::invalid_argument, {"row 0", "zero"});
  expect_error([&] { mean_ci95({}); }, Status::invalid_argument, {"no repetitions"});
  expect_error([&] { frechet_distance({Eigen::VectorXd::Zero(3), Eigen::MatrixXd::Identity(3, 3)},
                                      {Eigen::VectorXd::Zero(2), Eigen::MatrixXd::Identity(2, 2)}); },
               Status::invalid_argument, {"3", "2"});
}

}  // namespace
}  // namespace coamd::eval
