// The linear probe of table 4 (eval/linear_probe.h): its objective's gradient against finite
// differences, what it learns on constructed features (clusters it must separate, labels it cannot
// know), multi-label hits, bad input, and `eval probe` on a labelled procedural split, with Bandai-2
// from the shared data when it is there.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <random>

#include "eval/linear_probe.h"
#include "eval_fixture.h"
#include "io/atomic_file.h"
#include "op_test.h"

namespace coamd::test {
namespace {

// Rows of `dims` normal values around the centre of each row's class.
eval::Embeddings around(const std::vector<std::vector<double>>& centres, const std::vector<std::vector<int>>& classes,
                        double noise, std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, noise);
  eval::Embeddings e;
  e.rows = static_cast<int>(classes.size());
  e.dims = static_cast<int>(centres[0].size());
  for (const auto& of : classes)
    for (int d = 0; d < e.dims; ++d) e.values.push_back(static_cast<float>(centres[of[0]][d] + normal(rng)));
  return e;
}

std::vector<std::vector<int>> random_classes(int rows, int classes, std::mt19937_64& rng) {
  std::vector<std::vector<int>> out;
  for (int i = 0; i < rows; ++i) out.push_back({static_cast<int>(rng() % uint64_t(classes))});
  return out;
}

std::vector<std::vector<double>> random_centres(int classes, int dims, double spread, std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, spread);
  std::vector<std::vector<double>> centres(classes, std::vector<double>(dims));
  for (auto& c : centres)
    for (double& v : c) v = normal(rng);
  return centres;
}

TEST(LinearProbe, ObjectiveGradientMatchesCentralDifferences) {
  std::mt19937_64 rng(fresh_seed());
  std::normal_distribution<double> normal;
  eval::ProbeProblem p;
  p.rows = 17;
  p.dims = 5;
  p.classes = 4;
  p.l2 = 0.3;
  for (int i = 0; i < p.rows * p.dims; ++i) p.z.push_back(normal(rng));
  for (int i = 0; i < p.rows; ++i) {  // one or two classes each
    std::vector<int> of = {static_cast<int>(rng() % 4)};
    if (rng() % 2) of.push_back((of[0] + 1 + static_cast<int>(rng() % 3)) % 4);
    p.targets.push_back(of);
  }
  std::vector<double> w(size_t(p.classes) * (p.dims + 1)), g;
  for (double& v : w) v = 0.5 * normal(rng);
  eval::probe_objective(p, w, &g);
  ASSERT_EQ(g.size(), w.size());
  const double h = 1e-5;
  for (size_t k = 0; k < w.size(); ++k) {
    std::vector<double> up = w, down = w;
    up[k] += h;
    down[k] -= h;
    const double fd = (eval::probe_objective(p, up, nullptr) - eval::probe_objective(p, down, nullptr)) / (2 * h);
    EXPECT_NEAR(g[k], fd, 1e-7 + 1e-6 * std::abs(fd)) << "weight " << k;
  }
}

TEST(LinearProbe, SeparatesClustersAndGeneralisesToFreshRows) {
  std::mt19937_64 rng(fresh_seed());
  const auto centres = random_centres(5, 8, 3.0, rng);
  const auto train_classes = random_classes(300, 5, rng), test_classes = random_classes(300, 5, rng);
  const eval::Embeddings train = around(centres, train_classes, 0.3, rng), test = around(centres, test_classes, 0.3, rng);
  const eval::LinearProbe probe = eval::fit_linear_probe(train, train_classes, 5);
  EXPECT_LT(probe.iterations, eval::ProbeFitOptions{}.max_iterations) << "the fit did not converge";
  EXPECT_GE(eval::probe_top1(probe, train, train_classes), 0.99);
  EXPECT_GE(eval::probe_top1(probe, test, test_classes), 0.99);
}

TEST(LinearProbe, LabelsTheFeaturesDoNotCarryStayNearChance) {
  std::mt19937_64 rng(fresh_seed());
  const auto centres = random_centres(1, 8, 1.0, rng);  // one cloud for every class
  const auto train_classes = random_classes(400, 4, rng), test_classes = random_classes(400, 4, rng);
  std::vector<std::vector<int>> same(400, {0});
  const eval::Embeddings train = around(centres, same, 1.0, rng), test = around(centres, same, 1.0, rng);
  const eval::LinearProbe probe = eval::fit_linear_probe(train, train_classes, 4);
  // Chance is 0.25 (standard deviation 0.022 over 400 rows).
  EXPECT_LT(eval::probe_top1(probe, test, test_classes), 0.4);
}

TEST(LinearProbe, AMultiLabelRowIsAHitOnAnyOfItsClassesAndUnlabelledRowsAreLeftOut) {
  std::mt19937_64 rng(fresh_seed());
  const auto centres = random_centres(3, 4, 5.0, rng);
  const auto classes = random_classes(90, 3, rng);
  const eval::Embeddings x = around(centres, classes, 0.1, rng);
  const eval::LinearProbe probe = eval::fit_linear_probe(x, classes, 3);
  std::vector<std::vector<int>> other(90), both(90), half(90);
  for (int i = 0; i < 90; ++i) {
    other[i] = {(classes[i][0] + 1) % 3};
    both[i] = {other[i][0], classes[i][0]};
    if (i % 2) half[i] = classes[i];  // the others unlabelled
  }
  EXPECT_EQ(eval::probe_top1(probe, x, classes), 1.0);
  EXPECT_EQ(eval::probe_top1(probe, x, other), 0.0);
  EXPECT_EQ(eval::probe_top1(probe, x, both), 1.0);
  EXPECT_EQ(eval::probe_top1(probe, x, half), 1.0);
}

TEST(LinearProbe, RowsWithoutAClassOrWithAnUnknownOneAreErrors) {
  eval::Embeddings x;
  x.rows = 2;
  x.dims = 1;
  x.values = {0.f, 1.f};
  EXPECT_THROW(eval::fit_linear_probe(x, {{}, {}}, 2), Error);
  EXPECT_THROW(eval::fit_linear_probe(x, {{0}, {2}}, 2), Error);
  EXPECT_THROW(eval::fit_linear_probe(x, {{0}}, 2), Error);
}

TEST(LinearProbe, WeightDecayIsChosenAmongTheCandidatesByCrossValidation) {
  std::mt19937_64 rng(fresh_seed());
  const auto centres = random_centres(3, 6, 1.0, rng);
  const auto classes = random_classes(60, 3, rng);
  const eval::Embeddings x = around(centres, classes, 1.0, rng);
  eval::ProbeSelection selection;
  const double chosen = eval::select_probe_l2(x, classes, 3, selection);
  EXPECT_NE(std::find(selection.l2.begin(), selection.l2.end(), chosen), selection.l2.end());
  EXPECT_EQ(eval::select_probe_l2(x, classes, 3, selection), chosen);  // no randomness
  selection.l2 = {0.5};
  EXPECT_EQ(eval::select_probe_l2(x, classes, 3, selection), 0.5);
  selection.l2 = {0.1, 1.0};
  selection.folds = 1;
  EXPECT_THROW(eval::select_probe_l2(x, classes, 3, selection), Error);
}

void expect_rows(const eval::ProbeReport& r) {
  ASSERT_EQ(r.rows.size(), 4u);
  const char* names[][2] = {{"trained", "J"}, {"trained", "J+B+M"}, {"untrained", "J"}, {"untrained", "J+B+M"}};
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(r.rows[i].recognizer, names[i][0]);
    EXPECT_EQ(r.rows[i].modality, names[i][1]);
    EXPECT_GE(r.rows[i].test_top1, 0.0);
    EXPECT_LE(r.rows[i].test_top1, 1.0);
    const auto& l2 = eval::ProbeSelection{}.l2;
    EXPECT_NE(std::find(l2.begin(), l2.end(), r.rows[i].l2), l2.end());
  }
}

TEST(LinearProbe, EvalProbeOnALabelledProceduralSplit) {
  eval::ProbeOptions o;
  o.data_dir = fixture().data;
  o.checkpoint = fixture().bundle + "/recognizer.safetensors";
  const eval::ProbeReport r = eval::evaluate_linear_probe(ctx(), o);
  EXPECT_GT(r.train_clips, 20);
  EXPECT_GT(r.test_clips, 0);
  EXPECT_GT(r.classes, 1);
  expect_rows(r);
  // Distinct clips have distinct embeddings even from random towers, and the probe has more
  // dimensions than there are train clips: it fits them.
  for (const auto& row : r.rows) EXPECT_GE(row.train_top1, 0.9) << row.recognizer << " " << row.modality;
  const eval::ProbeReport again = eval::evaluate_linear_probe(ctx(), o);
  for (size_t i = 0; i < r.rows.size(); ++i) EXPECT_EQ(again.rows[i].test_top1, r.rows[i].test_top1);
  EXPECT_NE(eval::probe_markdown(r).find("| untrained | J+B+M |"), std::string::npos);
}

TEST(LinearProbe, EvalProbeNeedsLabels) {
  eval::ProbeOptions o;
  o.data_dir = fixture().data;
  o.checkpoint = fixture().bundle + "/recognizer.safetensors";
  o.labels = (fixture().dir.path() / "no-labels.json").string();
  io::write_file_atomic(o.labels, "{}\n");
  EXPECT_THROW(eval::evaluate_linear_probe(ctx(), o), Error);
}

}  // namespace
}  // namespace coamd::test
