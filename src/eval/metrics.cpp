#include "eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <random>
#include <string>

#include "ops/philox.h"
#include "runtime/error.h"

namespace coamd::eval {
namespace {

std::string shape(const Features& x) {
  return "[" + std::to_string(x.rows()) + ", " + std::to_string(x.cols()) + "]";
}

void require_finite(const char* metric, const Features& x, const char* what) {
  require(x.allFinite(), std::string(metric) + ": the " + what + " embeddings " + shape(x) +
                             " hold a non-finite value");
}

// Two row-paired embedding sets of one width, both finite and non-empty.
void require_paired(const char* metric, const Features& text, const Features& motion) {
  require(text.rows() == motion.rows() && text.cols() == motion.cols() && text.cols() > 0,
          std::string(metric) + ": text embeddings " + shape(text) + " and motion embeddings " +
              shape(motion) + " must be paired rows of one non-zero width");
  require_finite(metric, text, "text");
  require_finite(metric, motion, "motion");
}

// The eigenvalues of a symmetric PSD matrix. They come with an absolute error of about
// d * eps * max|lambda|, so those below that are zeros of a singular matrix (fewer samples than
// dimensions) and are set to 0: their square roots would otherwise add up to ~d * 1e-8.
Eigen::VectorXd psd_eigenvalues(const Eigen::MatrixXd& m, Eigen::MatrixXd* vectors = nullptr) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(
      m, vectors ? Eigen::ComputeEigenvectors : Eigen::EigenvaluesOnly);
  if (solver.info() != Eigen::Success)
    fail(Status::numeric_error, "fid: the eigen-decomposition of a covariance did not converge");
  if (vectors) *vectors = solver.eigenvectors();
  Eigen::VectorXd lambda = solver.eigenvalues();
  const double noise = double(m.rows()) * std::numeric_limits<double>::epsilon() *
                       lambda.cwiseAbs().maxCoeff();
  for (double& l : lambda)
    if (l <= noise) l = 0;
  return lambda;
}

}  // namespace

MatchingScores matching_scores(const Features& text, const Features& motion, int batch) {
  const char* metric = "matching_scores";
  require_paired(metric, text, motion);
  require(batch >= 1 && text.rows() >= batch,
          std::string(metric) + ": needs at least one full batch of " + std::to_string(batch) +
              " pairs, got " + std::to_string(text.rows()));
  MatchingScores s;
  const int batches = static_cast<int>(text.rows() / batch);
  for (int b = 0; b < batches; ++b) {
    const int first = b * batch;
    for (int i = first; i < first + batch; ++i) {
      const double own = (text.row(i) - motion.row(i)).norm();
      int nearer = 0, tied = 0;
      for (int j = first; j < first + batch; ++j) {
        if (j == i) continue;
        const double d = (text.row(i) - motion.row(j)).norm();
        nearer += d < own;
        tied += d == own;
      }
      // The true pair's position is uniform over nearer .. nearer + tied.
      for (int k = 0; k < 3; ++k)
        s.r_precision[k] += std::clamp(k + 1 - nearer, 0, tied + 1) / double(tied + 1);
      s.mm_dist += own;
    }
  }
  s.samples = batches * batch;
  for (double& r : s.r_precision) r /= s.samples;
  s.mm_dist /= s.samples;
  return s;
}

GaussianFit fit_gaussian(const Features& x) {
  require(x.rows() >= 2 && x.cols() > 0,
          "fit_gaussian: needs at least 2 embeddings of non-zero width, got " + shape(x));
  require_finite("fit_gaussian", x, "");
  GaussianFit g;
  g.mean = x.colwise().mean().transpose();
  const Eigen::MatrixXd centred = x.rowwise() - g.mean.transpose();
  g.cov = centred.transpose() * centred / double(x.rows() - 1);
  return g;
}

double frechet_distance(const GaussianFit& a, const GaussianFit& b) {
  const auto d = a.mean.size();
  require(d > 0 && b.mean.size() == d && a.cov.rows() == d && a.cov.cols() == d &&
              b.cov.rows() == d && b.cov.cols() == d,
          "frechet_distance: means of " + std::to_string(a.mean.size()) + " and " +
              std::to_string(b.mean.size()) + " dimensions need square covariances of that size");
  Eigen::MatrixXd vectors;
  const Eigen::VectorXd lambda = psd_eigenvalues(a.cov, &vectors);
  const Eigen::MatrixXd root = vectors * lambda.cwiseSqrt().asDiagonal() * vectors.transpose();
  Eigen::MatrixXd product = root * b.cov * root;
  product = 0.5 * (product + product.transpose());  // symmetric up to rounding: make it exactly so
  const double trace_sqrt = psd_eigenvalues(product).cwiseSqrt().sum();
  // Non-negative in exact arithmetic; rounding leaves about -1e-12 for identical fits.
  return std::max(0.0, (a.mean - b.mean).squaredNorm() + a.cov.trace() + b.cov.trace() - 2.0 * trace_sqrt);
}

double fid(const Features& real, const Features& generated) {
  require(real.cols() == generated.cols(), "fid: real embeddings " + shape(real) +
                                               " and generated embeddings " + shape(generated) +
                                               " differ in width");
  return frechet_distance(fit_gaussian(real), fit_gaussian(generated));
}

IndexPairs draw_pairs(int n, int pairs, uint64_t seed) {
  require(pairs >= 1 && pairs <= n, "draw_pairs: " + std::to_string(pairs) +
                                        " pairs without replacement need at least as many "
                                        "samples, got " + std::to_string(n));
  std::mt19937_64 rng(seed);
  auto without_replacement = [&] {
    std::vector<int> pool(n);
    std::iota(pool.begin(), pool.end(), 0);
    for (int k = 0; k < pairs; ++k) std::swap(pool[k], pool[k + rng() % uint64_t(n - k)]);
    pool.resize(pairs);
    return pool;
  };
  IndexPairs p;
  p.first = without_replacement();
  p.second = without_replacement();
  return p;
}

int diversity_pairs(int n) { return n > 300 ? 300 : std::min(n, 100); }

namespace {

// Mean distance over pairs of rows offset + first[k], offset + second[k].
double mean_pair_distance(const Features& x, int offset, const IndexPairs& p) {
  double sum = 0;
  for (size_t k = 0; k < p.first.size(); ++k)
    sum += (x.row(offset + p.first[k]) - x.row(offset + p.second[k])).norm();
  return sum / double(p.first.size());
}

}  // namespace

double diversity(const Features& generated, int pairs, uint64_t seed) {
  require(generated.cols() > 0, "diversity: embeddings " + shape(generated) + " have no width");
  require_finite("diversity", generated, "generated");
  return mean_pair_distance(generated, 0,
                            draw_pairs(static_cast<int>(generated.rows()), pairs, seed));
}

double multimodality(const Features& generated, int per_prompt, int pairs, uint64_t seed) {
  require(per_prompt >= 1 && generated.cols() > 0 && generated.rows() >= per_prompt &&
              generated.rows() % per_prompt == 0,
          "multimodality: embeddings " + shape(generated) + " must be whole groups of " +
              std::to_string(per_prompt) + " generations per prompt");
  require_finite("multimodality", generated, "generated");
  const int prompts = static_cast<int>(generated.rows() / per_prompt);
  double sum = 0;
  for (int p = 0; p < prompts; ++p)
    sum += mean_pair_distance(generated, p * per_prompt,
                              draw_pairs(per_prompt, pairs, ops::philox::derive_seed(seed, p)));
  return sum / prompts;  // every prompt has the same number of pairs
}

double clip_score(const Features& text, const Features& motion) {
  const char* metric = "clip_score";
  require_paired(metric, text, motion);
  require(text.rows() > 0, std::string(metric) + ": no embeddings");
  double sum = 0;
  for (Eigen::Index i = 0; i < text.rows(); ++i) {
    const double nt = text.row(i).norm(), nm = motion.row(i).norm();
    require(nt > 0 && nm > 0, std::string(metric) + ": row " + std::to_string(i) +
                                  " has a zero embedding (no direction)");
    sum += text.row(i).dot(motion.row(i)) / (nt * nm);
  }
  return sum / double(text.rows());
}

MeanInterval mean_ci95(const std::vector<double>& values) {
  require(!values.empty(), "mean_ci95: no repetitions");
  MeanInterval m;
  m.n = static_cast<int>(values.size());
  for (double v : values) {
    require(std::isfinite(v), "mean_ci95: a repetition's value is not finite");
    m.mean += v;
  }
  m.mean /= m.n;
  double var = 0;
  for (double v : values) var += (v - m.mean) * (v - m.mean);
  m.ci95 = 1.96 * std::sqrt(var / m.n) / std::sqrt(double(m.n));
  return m;
}

GenerationScores generation_scores(const Features& text, const Features& motion,
                                   const Features& real, int batch, uint64_t seed) {
  require_paired("generation_scores", text, motion);
  const int n = static_cast<int>(text.rows());
  const std::vector<int> order = draw_pairs(n, n, seed).first;
  Features text_shuffled(n, text.cols()), motion_shuffled(n, motion.cols());
  for (int i = 0; i < n; ++i) {
    text_shuffled.row(i) = text.row(order[i]);
    motion_shuffled.row(i) = motion.row(order[i]);
  }
  GenerationScores s;
  s.matching = matching_scores(text_shuffled, motion_shuffled, batch);
  s.fid = fid(real, motion);
  s.diversity = diversity(motion, diversity_pairs(n), ops::philox::derive_seed(seed, 1));
  s.clip_score = clip_score(text, motion);
  return s;
}

ScoreSummary summarise(const std::vector<GenerationScores>& repetitions) {
  auto over = [&](auto score) {
    std::vector<double> values;
    for (const GenerationScores& r : repetitions) values.push_back(score(r));
    return mean_ci95(values);
  };
  ScoreSummary s;
  for (int k = 0; k < 3; ++k)
    s.r_precision[k] = over([k](const GenerationScores& r) { return r.matching.r_precision[k]; });
  s.fid = over([](const GenerationScores& r) { return r.fid; });
  s.mm_dist = over([](const GenerationScores& r) { return r.matching.mm_dist; });
  s.diversity = over([](const GenerationScores& r) { return r.diversity; });
  s.clip_score = over([](const GenerationScores& r) { return r.clip_score; });
  return s;
}

std::string markdown_table(const std::vector<std::pair<std::string, ScoreSummary>>& rows) {
  std::string out =
      "| | R-precision top-1 | top-2 | top-3 | FID | MM-Dist | Diversity | CLIP-score |\n"
      "|---|---|---|---|---|---|---|---|\n";
  auto cell = [](const MeanInterval& m) {
    char text[64];
    std::snprintf(text, sizeof text, " %.3f ± %.3f |", m.mean, m.ci95);
    return std::string(text);
  };
  for (const auto& [name, s] : rows) {
    out += "| " + name + " |";
    for (const MeanInterval* m : {&s.r_precision[0], &s.r_precision[1], &s.r_precision[2], &s.fid,
                                  &s.mm_dist, &s.diversity, &s.clip_score})
      out += cell(*m);
    out += "\n";
  }
  return out;
}

}  // namespace coamd::eval
