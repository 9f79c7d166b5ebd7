// The learned-feature metrics of text-to-motion evaluation (issue 12; model-spec.md section 6.1,
// the T2M protocol): R-precision and MM-Dist, FID, Diversity, MultiModality, the CLIP-score
// analogue, and the mean with 95 % confidence interval over repetitions. Pure host code on
// evaluator embeddings, in double. Each function throws Status::invalid_argument (naming the
// metric and the sizes) for inputs it cannot score; none reads or writes anything else.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Dense>

namespace coamd::eval {

// Row-major [n, d]: row i is the embedding of sample i.
using Features = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct MatchingScores {
  std::array<double, 3> r_precision{};  // top-1, top-2, top-3
  double mm_dist = 0;
  int samples = 0;  // scored rows: full batches only (the protocol drops the last partial one)
};

// Text row i is paired with motion row i. Consecutive rows form batches of `batch` (the caller
// shuffles; a last partial batch is dropped, as the protocol's drop_last). Within a batch,
// d(i, j) = ||text_i - motion_j||_2 and the rank of text i is #{j != i : d(i, j) < d(i, i)};
// R-precision top-k = #{rank < k} / samples and MM-Dist = sum_i d(i, i) / samples. Ties are
// broken at random in expectation: with t motions as far as the true one, a text counts
// clamp(k - rank, 0, t + 1) / (t + 1) towards top-k, so a collapsed set of identical motions
// scores chance (k / batch), not 1. Needs at least one full batch.
MatchingScores matching_scores(const Features& text, const Features& motion, int batch = 32);

struct GaussianFit {
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
};
// Sample mean and covariance (divided by n - 1, as numpy's cov). Needs n >= 2 rows.
GaussianFit fit_gaussian(const Features& x);

// Frechet distance between N(m1, S1) and N(m2, S2):
//   ||m1 - m2||^2 + tr(S1) + tr(S2) - 2 tr((S1 S2)^(1/2)).
// S1 S2 is not symmetric; it is similar to R S2 R with R = S1^(1/2) (symmetric PSD), whose
// eigenvalues are real and non-negative, so tr((S1 S2)^(1/2)) = sum_k sqrt(lambda_k(R S2 R)) with
// two symmetric eigen-decompositions (eigenvalues below 0 from rounding are clamped to 0).
double frechet_distance(const GaussianFit& a, const GaussianFit& b);

// FID: the Frechet distance of the Gaussian fits of real and generated embeddings.
double fid(const Features& real, const Features& generated);

// `pairs` index pairs (first[k], second[k]) over n rows: each of the two lists drawn without
// replacement from [0, n) (partial Fisher-Yates on mt19937_64(seed)), independently of the other,
// as the protocol's two np.random.choice calls; so first[k] may equal second[k]. Needs pairs <= n.
struct IndexPairs {
  std::vector<int> first, second;
};
IndexPairs draw_pairs(int n, int pairs, uint64_t seed);

// The protocol's pair count for n generated samples: 300, or 100 when n <= 300; a set smaller than
// 100 (a tiny test set, where the protocol's script fails) uses all its n rows.
int diversity_pairs(int n);

// Diversity: mean_k ||x_first[k] - x_second[k]||_2 over draw_pairs(n, pairs, seed).
double diversity(const Features& generated, int pairs, uint64_t seed);

// MultiModality: rows come in groups of `per_prompt` generations of one prompt (row p *
// per_prompt + r is generation r of prompt p); per prompt, `pairs` pairs drawn among its
// generations (draw_pairs with a seed derived from `seed` and p), and the mean distance over all
// prompts' pairs. The protocol: 30 generations per prompt, 10 pairs.
double multimodality(const Features& generated, int per_prompt, int pairs, uint64_t seed);

// The CLIP-score analogue: mean_i cos(text_i, motion_i) = mean_i <t_i/|t_i|, m_i/|m_i|>. A zero
// row has no direction: Status::invalid_argument.
double clip_score(const Features& text, const Features& motion);

// Mean over repetitions and the half width of its 95 % confidence interval,
// 1.96 * std / sqrt(n) with the population std (ddof 0, numpy's default, as the T2M scripts).
struct MeanInterval {
  double mean = 0, ci95 = 0;
  int n = 0;
};
MeanInterval mean_ci95(const std::vector<double>& values);

// One repetition of the generation protocol for paired text and motion embeddings (row i of
// motion generated from, or captioned by, row i of text) against the real test motions: the pairs
// shuffled by `seed` (a permutation from draw_pairs) and scored in batches of `batch`
// (R-precision, MM-Dist), FID(real, motion), Diversity of motion (diversity_pairs(n) pairs, a seed
// derived from `seed`) and the CLIP-score analogue. The "Real" row passes real as motion.
struct GenerationScores {
  MatchingScores matching;
  double fid = 0, diversity = 0, clip_score = 0;
};
GenerationScores generation_scores(const Features& text, const Features& motion,
                                   const Features& real, int batch, uint64_t seed);

// Mean and 95 % interval of every score over repetitions.
struct ScoreSummary {
  std::array<MeanInterval, 3> r_precision;
  MeanInterval fid, mm_dist, diversity, clip_score;
};
ScoreSummary summarise(const std::vector<GenerationScores>& repetitions);

// The rows (name, summary) as a Markdown table in the layout of the paper's table 1:
// R-precision top-1/2/3, FID, MM-Dist, Diversity, CLIP-score, each "mean ± ci95" to 3 decimals.
std::string markdown_table(const std::vector<std::pair<std::string, ScoreSummary>>& rows);

}  // namespace coamd::eval
