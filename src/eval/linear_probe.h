// The linear probe of paper table 4 on data we can have: the recognizer is frozen, a linear
// softmax classifier is trained on its embeddings of a labelled train split, and its top-1 is
// measured on the test split, for J (the joint stream's embedding) and J+B+M (the fused one). The
// paper probes NTU-60/120 with a recognizer pre-trained on HumanML3D; here the target is any
// labelled directory (Bandai-2 with its stratified or leave-styles-out split, or a `coamd synth`
// set) and the recognizer whatever it was trained on (the default model's: procedural data). The
// paper's rows are other methods, which cannot be had here; the baseline row is the same probe on
// the recognizer's architecture at its initial parameters, so the table says what training added.
//
// The classifier: multinomial logistic regression on features standardised with the train split's
// per-dimension mean and deviation, scores s = W z + b; the objective is the mean cross-entropy of
// softmax(s) against a target spread evenly over the sample's classes (a multi-label clip), plus
// l2 / 2 * |W|^2 (biases not decayed). It is convex; Nesterov's accelerated gradient with the step
// 1 / L, L = lambda_max(Z1^T Z1 / n) / 2 + l2 (Z1: z with a column of ones; the softmax
// cross-entropy's Hessian is at most half the identity per sample), restarted when the objective
// rises, runs until the gradient's norm is below the tolerance. Deterministic: no randomness.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "eval/recognition.h"

namespace coamd::eval {

struct ProbeFitOptions {
  double l2 = 1e-3;
  int max_iterations = 1000;
  double tolerance = 1e-5;  // on the gradient's Euclidean norm
};

// The weight decay of the probe chosen as linear-probe protocols do: k-fold cross-validation on
// the train rows (fold of row i: i mod folds), the candidate with the best mean held-out top-1
// (the smaller one on a tie).
struct ProbeSelection {
  std::vector<double> l2 = {1e-4, 1e-3, 1e-2, 1e-1, 1.0};
  int folds = 5;
};
double select_probe_l2(const Embeddings& x, const std::vector<std::vector<int>>& classes, int num_classes,
                       const ProbeSelection& selection, ProbeFitOptions fit = {});

// A probe's training problem: standardised features [rows, dims] (row-major) and each row's
// classes (at least one each).
struct ProbeProblem {
  int rows = 0, dims = 0, classes = 0;
  std::vector<double> z;
  std::vector<std::vector<int>> targets;
  double l2 = 0;
};

// The objective at `weights` ([classes, dims + 1] row-major: class c's weights, then its bias);
// with `gradient`, its gradient there (same layout).
double probe_objective(const ProbeProblem& problem, const std::vector<double>& weights, std::vector<double>* gradient);

struct LinearProbe {
  int dims = 0, classes = 0;
  std::vector<double> mean, inv_std;  // [dims]: z = (x - mean) * inv_std
  std::vector<double> weights;        // [classes, dims + 1]
  int iterations = 0;                 // of the fit
  double objective = 0;               // at the end of the fit
  int predict(const float* x) const;  // the class of the highest score
};

// Fits a probe to the rows of `x` that have a class (`classes` aligned with x's rows; ids in
// [0, num_classes)). Status::invalid_argument when no row has a class or an id is out of range.
LinearProbe fit_linear_probe(const Embeddings& x, const std::vector<std::vector<int>>& classes, int num_classes,
                             const ProbeFitOptions& options = {});

// The share of the rows with a class whose predicted class is one of theirs.
double probe_top1(const LinearProbe& probe, const Embeddings& x, const std::vector<std::vector<int>>& classes);

struct ProbeOptions {
  std::string data_dir, checkpoint;  // checkpoint "": the default model's recognizer
  std::string train_split = "train", test_split = "test";
  int limit = 0;                             // > 0: the first `limit` entries of each split
  std::vector<std::string> held_out_styles;  // Bandai-2: the leave-styles-out split
  std::string labels;                        // class file; empty: the directory's default
  bool ema = true;
  uint64_t baseline_seed = 0;  // the initial parameters of the untrained baseline
  ProbeSelection selection;    // one candidate: that weight decay, no cross-validation
  ProbeFitOptions fit;         // its l2 is the selection's
};

struct ProbeRow {
  std::string recognizer;  // "trained" or "untrained"
  std::string modality;    // "J" or "J+B+M"
  double train_top1 = 0, test_top1 = 0;
  double l2 = 0;  // the weight decay selected
  int iterations = 0;
};

struct ProbeReport {
  int train_clips = 0, test_clips = 0, classes = 0;  // labelled clips
  double majority_top1 = 0;  // test top-1 of always answering the train split's most common class
  std::vector<ProbeRow> rows;
};

// Status::invalid_argument naming the directory when a split has no labelled clip or the
// skeleton differs from the recognizer's.
ProbeReport evaluate_linear_probe(Context& ctx, const ProbeOptions& options);

std::string probe_markdown(const ProbeReport& report);
nlohmann::json json_report(const ProbeReport& report);

}  // namespace coamd::eval
