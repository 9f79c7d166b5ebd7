#include "eval/linear_probe.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "data/class_labels.h"
#include "data/motion_split.h"
#include "generate/bundle.h"
#include "runtime/error.h"

namespace coamd::eval {
namespace {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// [rows, dims + 1]: the features with a trailing column of ones (the biases' input).
RowMatrix with_ones(const ProbeProblem& p) {
  RowMatrix z1(p.rows, p.dims + 1);
  z1.leftCols(p.dims) = Eigen::Map<const RowMatrix>(p.z.data(), p.rows, p.dims);
  z1.col(p.dims).setOnes();
  return z1;
}

double objective_of(const ProbeProblem& p, const RowMatrix& z1, const RowMatrix& w, RowMatrix* gradient) {
  RowMatrix scores = z1 * w.transpose();  // [rows, classes]
  double loss = 0;
  for (int i = 0; i < p.rows; ++i) {
    auto s = scores.row(i);
    const double top = s.maxCoeff();
    const double log_sum = top + std::log((s.array() - top).exp().sum());
    const double share = 1.0 / static_cast<double>(p.targets[i].size());
    for (int c : p.targets[i]) loss -= share * (s(c) - log_sum);
    if (gradient) {  // d loss_i / d s = softmax(s) - target
      s = (s.array() - log_sum).exp().matrix();
      for (int c : p.targets[i]) s(c) -= share;
    }
  }
  const double n = p.rows;
  const auto decayed = w.leftCols(p.dims);
  if (gradient) {
    *gradient = scores.transpose() * z1 / n;
    gradient->leftCols(p.dims) += p.l2 * decayed;
  }
  return loss / n + 0.5 * p.l2 * decayed.squaredNorm();
}

// The largest eigenvalue of z1^T z1 / n by power iteration (a bound for the step size: slightly
// over it is safe, the restart absorbs the rest).
double largest_eigenvalue(const RowMatrix& z1) {
  const Eigen::MatrixXd gram = z1.transpose() * z1 / static_cast<double>(z1.rows());
  Eigen::VectorXd v = Eigen::VectorXd::Ones(gram.rows()).normalized();
  double lambda = 0;
  for (int k = 0; k < 200; ++k) {
    const Eigen::VectorXd next = gram * v;
    const double norm = next.norm();
    if (norm == 0) break;
    const bool settled = std::abs(norm - lambda) <= 1e-9 * norm;
    lambda = norm;
    v = next / norm;
    if (settled) break;
  }
  return lambda * 1.01;
}

}  // namespace

double probe_objective(const ProbeProblem& p, const std::vector<double>& weights, std::vector<double>* gradient) {
  require(static_cast<int64_t>(weights.size()) == int64_t(p.classes) * (p.dims + 1),
          "probe_objective: weights must be [classes, dims + 1]");
  const RowMatrix w = Eigen::Map<const RowMatrix>(weights.data(), p.classes, p.dims + 1);
  RowMatrix g;
  const double value = objective_of(p, with_ones(p), w, gradient ? &g : nullptr);
  if (gradient) gradient->assign(g.data(), g.data() + g.size());
  return value;
}

int LinearProbe::predict(const float* x) const {
  int best = 0;
  double best_score = 0;
  for (int c = 0; c < classes; ++c) {
    const double* w = weights.data() + size_t(c) * (dims + 1);
    double score = w[dims];
    for (int d = 0; d < dims; ++d) score += w[d] * (x[d] - mean[d]) * inv_std[d];
    if (c == 0 || score > best_score) best = c, best_score = score;
  }
  return best;
}

LinearProbe fit_linear_probe(const Embeddings& x, const std::vector<std::vector<int>>& classes, int num_classes,
                             const ProbeFitOptions& options) {
  require(static_cast<int>(classes.size()) == x.rows, "linear probe: one class list per row is needed");
  require(num_classes >= 1, "linear probe: no classes");
  LinearProbe probe;
  probe.dims = x.dims;
  probe.classes = num_classes;
  ProbeProblem p;
  p.dims = x.dims;
  p.classes = num_classes;
  p.l2 = options.l2;
  std::vector<int> kept;
  for (int i = 0; i < x.rows; ++i) {
    if (classes[i].empty()) continue;
    for (int c : classes[i])
      require(c >= 0 && c < num_classes, "linear probe: class id " + std::to_string(c) + " out of range");
    kept.push_back(i);
    p.targets.push_back(classes[i]);
  }
  require(!kept.empty(), "linear probe: no row has a class");
  p.rows = static_cast<int>(kept.size());

  // Standardise with the train rows' statistics (a constant dimension keeps a unit scale).
  probe.mean.assign(p.dims, 0.0);
  probe.inv_std.assign(p.dims, 1.0);
  for (int i : kept)
    for (int d = 0; d < p.dims; ++d) probe.mean[d] += x.row(i)[d];
  for (double& m : probe.mean) m /= p.rows;
  std::vector<double> var(p.dims, 0.0);
  for (int i : kept)
    for (int d = 0; d < p.dims; ++d) var[d] += std::pow(x.row(i)[d] - probe.mean[d], 2);
  for (int d = 0; d < p.dims; ++d)
    if (var[d] > 0) probe.inv_std[d] = 1.0 / std::sqrt(var[d] / p.rows);
  p.z.resize(size_t(p.rows) * p.dims);
  for (int k = 0; k < p.rows; ++k)
    for (int d = 0; d < p.dims; ++d) p.z[size_t(k) * p.dims + d] = (x.row(kept[k])[d] - probe.mean[d]) * probe.inv_std[d];

  const RowMatrix z1 = with_ones(p);
  const double step = 1.0 / (0.5 * largest_eigenvalue(z1) + p.l2);
  RowMatrix w = RowMatrix::Zero(p.classes, p.dims + 1), previous = w, g;
  double value = objective_of(p, z1, w, nullptr), momentum = 1;
  int k = 0;
  for (; k < options.max_iterations; ++k) {
    const double next_momentum = 0.5 * (1 + std::sqrt(1 + 4 * momentum * momentum));
    const RowMatrix y = w + ((momentum - 1) / next_momentum) * (w - previous);
    objective_of(p, z1, y, &g);
    if (g.norm() < options.tolerance) break;
    previous = w;
    w = y - step * g;
    const double next_value = objective_of(p, z1, w, nullptr);
    if (next_value > value) {  // restart: momentum overshot
      w = previous;
      momentum = 1;
      continue;
    }
    value = next_value;
    momentum = next_momentum;
  }
  probe.weights.assign(w.data(), w.data() + w.size());
  probe.iterations = k;
  probe.objective = value;
  return probe;
}

double probe_top1(const LinearProbe& probe, const Embeddings& x, const std::vector<std::vector<int>>& classes) {
  require(static_cast<int>(classes.size()) == x.rows && x.dims == probe.dims,
          "linear probe: the rows, their classes and the probe do not match");
  return top1_share(classes, [&](int i) { return probe.predict(x.row(i)); });
}

double select_probe_l2(const Embeddings& x, const std::vector<std::vector<int>>& classes, int num_classes,
                       const ProbeSelection& selection, ProbeFitOptions fit) {
  require(!selection.l2.empty(), "linear probe: no weight decay to choose from");
  if (selection.l2.size() == 1) return selection.l2[0];
  require(selection.folds >= 2, "linear probe: cross-validation needs at least 2 folds");
  double best = selection.l2[0], best_top1 = -1;
  for (double l2 : selection.l2) {
    fit.l2 = l2;
    double top1 = 0;
    for (int fold = 0; fold < selection.folds; ++fold) {
      std::vector<std::vector<int>> train = classes, held = classes;  // unlabelled rows are left out
      for (int i = 0; i < x.rows; ++i) (i % selection.folds == fold ? train : held)[i].clear();
      top1 += probe_top1(fit_linear_probe(x, train, num_classes, fit), x, held);
    }
    if (top1 > best_top1) best = l2, best_top1 = top1;
  }
  return best;
}

ProbeReport evaluate_linear_probe(Context& ctx, const ProbeOptions& o) {
  const train::MarCheckpoint ckpt = generate::read_bundle_recognizer(o.checkpoint);
  struct Split {
    data::Dataset dataset;
    data::EntryClasses classes;
    std::vector<data::Motion> motions;
  };
  auto load = [&](const std::string& name) {
    Split s;
    s.dataset = data::load_motion_split(o.data_dir, name, o.limit, o.held_out_styles);
    require(s.dataset.skeleton && s.dataset.skeleton->num_joints() == ckpt.config.joints,
            "eval probe: the skeleton of '" + o.data_dir + "' does not match the recognizer's");
    s.classes = o.labels.empty() ? data::default_entry_classes(o.data_dir, s.dataset)
                                 : data::read_entry_classes(o.labels, s.dataset);
    require(s.classes.labelled() > 0, "eval probe: split '" + name + "' of '" + o.data_dir + "' has no labelled clip");
    s.motions = entry_motions(s.dataset, ckpt.max_frames);
    return s;
  };
  const Split train = load(o.train_split), test = load(o.test_split);
  require(train.classes.names == test.classes.names,
          "eval probe: the splits of '" + o.data_dir + "' name different classes");

  ProbeReport r;
  r.train_clips = train.classes.labelled();
  r.test_clips = test.classes.labelled();
  r.classes = static_cast<int>(train.classes.names.size());
  std::vector<int> counts(r.classes, 0);
  for (const auto& of : train.classes.of_entry)
    for (int c : of) ++counts[c];
  const int majority = static_cast<int>(std::max_element(counts.begin(), counts.end()) - counts.begin());
  for (const auto& of : test.classes.of_entry)
    r.majority_top1 += std::count(of.begin(), of.end(), majority) > 0;
  r.majority_top1 /= r.test_clips;

  const auto trained = train::load_recognizer(ctx, ckpt, o.ema);
  models::Recognizer untrained(ctx, ckpt.config, ckpt.vocabulary, o.baseline_seed);
  for (models::Recognizer* mar : {trained.get(), &untrained}) {
    auto embed = [&](const Split& s) {
      std::vector<const data::Motion*> motions;
      for (const data::Motion& m : s.motions) motions.push_back(&m);
      return embed_motions_all(ctx, *mar, ckpt.stats, motions);
    };
    const auto train_e = embed(train), test_e = embed(test);
    for (const auto& [modality, which] : {std::pair{"J", models::kJoint}, std::pair{"J+B+M", models::kFused}}) {
      ProbeFitOptions fit = o.fit;
      fit.l2 = select_probe_l2(train_e[which], train.classes.of_entry, r.classes, o.selection, fit);
      const LinearProbe probe = fit_linear_probe(train_e[which], train.classes.of_entry, r.classes, fit);
      ProbeRow row;
      row.l2 = fit.l2;
      row.recognizer = mar == &untrained ? "untrained" : "trained";
      row.modality = modality;
      row.train_top1 = probe_top1(probe, train_e[which], train.classes.of_entry);
      row.test_top1 = probe_top1(probe, test_e[which], test.classes.of_entry);
      row.iterations = probe.iterations;
      r.rows.push_back(row);
    }
  }
  return r;
}

std::string probe_markdown(const ProbeReport& r) {
  std::ostringstream out;
  char line[256];
  out << "| Recognizer | Modality | Test top-1 | Train top-1 | Weight decay |\n|---|---|---|---|---|\n";
  for (const ProbeRow& row : r.rows) {
    std::snprintf(line, sizeof line, "| %s | %s | %.3f | %.3f | %g |\n", row.recognizer.c_str(), row.modality.c_str(),
                  row.test_top1, row.train_top1, row.l2);
    out << line;
  }
  std::snprintf(line, sizeof line, "| majority class | | %.3f | | |\n\n%d train and %d test clips, %d classes\n",
                r.majority_top1, r.train_clips, r.test_clips, r.classes);
  out << line;
  return out.str();
}

nlohmann::json json_report(const ProbeReport& r) {
  nlohmann::json rows = nlohmann::json::array();
  for (const ProbeRow& row : r.rows)
    rows.push_back({{"recognizer", row.recognizer},
                    {"modality", row.modality},
                    {"test_top1", row.test_top1},
                    {"train_top1", row.train_top1},
                    {"l2", row.l2},
                    {"iterations", row.iterations}});
  return {{"train_clips", r.train_clips},
          {"test_clips", r.test_clips},
          {"classes", r.classes},
          {"majority_top1", r.majority_top1},
          {"rows", rows}};
}

}  // namespace coamd::eval
