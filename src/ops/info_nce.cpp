#include "ops/info_nce.h"

#include <string>

#include "ops/check.h"
#include "ops/reduce.h"

namespace coamd::ops {
namespace {

int check_info_nce(const char* op, const Tensor& sim, const Tensor& exclude, float temperature) {
  require(sim.rank() == 2 && sim.dim(0) == sim.dim(1) && sim.dim(0) >= 1,
          std::string(op) + ": similarity '" + sim.name + "' " + shape_string(sim.shape) +
              " must be a non-empty square [N, N]");
  if (!exclude.empty()) require_shape(exclude, sim.shape, op);
  require(temperature > 0.0f,
          std::string(op) + ": temperature must be > 0, got " + std::to_string(temperature));
  return checked_int(op, sim.dim(0));
}

// The summaries of the n rows and n columns (see kernels/info_nce.cl), [2, 2N]: the first stage
// of forward and backward alike.
Tensor summarise_lines(Context& ctx, const Tensor& sim, const Tensor& exclude, int n,
                       float inv_temp) {
  const Tensor lines = make_tensor(ctx, {2, 2 * int64_t{n}}, "info_nce lines");
  const int has_exclude = exclude.empty() ? 0 : 1;
  ctx.launch("info_nce", "info_nce_lines", Range::linear(2 * size_t(n)), lines, sim,
             has_exclude ? exclude : sim, has_exclude, n, inv_temp);
  return lines;
}

struct ClassDims {
  int rows, classes;
};

ClassDims check_cross_entropy(const char* op, const Tensor& logits, const Tensor& targets) {
  require(logits.rank() == 2 && logits.dim(0) >= 1 && logits.dim(1) >= 1,
          std::string(op) + ": logits '" + logits.name + "' " + shape_string(logits.shape) +
              " must be a non-empty [rows, classes]");
  require(targets.dtype == DType::i32 && targets.numel() == logits.dim(0),
          std::string(op) + ": targets '" + targets.name + "' " + shape_string(targets.shape) +
              " must be int32 with one element per row of '" + logits.name + "'");
  return {checked_int(op, logits.dim(0)), checked_int(op, logits.dim(1))};
}

// Per-row (loss, valid, top, lg) and their column sums: the first two stages of both passes.
struct RowStats {
  Tensor stats, sums;
};

RowStats cross_entropy_stats(Context& ctx, const Tensor& logits, const Tensor& targets,
                             const ClassDims& d) {
  RowStats s{make_tensor(ctx, {int64_t{d.rows}, 4}, "cross_entropy rows"),
             make_tensor(ctx, {4}, "cross_entropy sums")};
  ctx.launch("info_nce", "cross_entropy_rows", Range::linear(d.rows), s.stats, logits, targets,
             d.rows, d.classes);
  column_sums(ctx, s.sums, s.stats, d.rows, 4, false);
  return s;
}

}  // namespace

void info_nce_forward(Context& ctx, const Tensor& loss, const Tensor& sim, const Tensor& exclude,
                      float temperature) {
  const char* op = "info_nce_forward";
  const int n = check_info_nce(op, sim, exclude, temperature);
  require(loss.numel() == 1, std::string(op) + ": loss '" + loss.name + "' " +
                                 shape_string(loss.shape) + " must have one element");
  const float inv_temp = 1.0f / temperature;
  const Tensor lines = summarise_lines(ctx, sim, exclude, n, inv_temp);
  ctx.launch("info_nce", "info_nce_finish", Range::linear(1), loss, lines, sim, n, inv_temp);
}

void info_nce_backward(Context& ctx, const Tensor& d_sim, const Tensor& sim, const Tensor& exclude,
                       float temperature, float grad_scale) {
  const char* op = "info_nce_backward";
  const int n = check_info_nce(op, sim, exclude, temperature);
  require_shape(d_sim, sim.shape, op);
  const float inv_temp = 1.0f / temperature;
  const Tensor lines = summarise_lines(ctx, sim, exclude, n, inv_temp);
  const int has_exclude = exclude.empty() ? 0 : 1;
  ctx.launch("info_nce", "info_nce_backward", Range::linear(n), d_sim, sim,
             has_exclude ? exclude : sim, lines, has_exclude, n, inv_temp, grad_scale);
}

void cross_entropy_forward(Context& ctx, const Tensor& loss, const Tensor& logits,
                           const Tensor& targets) {
  const char* op = "cross_entropy_forward";
  const ClassDims d = check_cross_entropy(op, logits, targets);
  require(loss.numel() == 1, std::string(op) + ": loss '" + loss.name + "' " +
                                 shape_string(loss.shape) + " must have one element");
  const RowStats s = cross_entropy_stats(ctx, logits, targets, d);
  ctx.launch("info_nce", "cross_entropy_mean", Range::linear(1), loss, s.sums);
}

void cross_entropy_backward(Context& ctx, const Tensor& d_logits, const Tensor& logits,
                            const Tensor& targets, float grad_scale) {
  const char* op = "cross_entropy_backward";
  const ClassDims d = check_cross_entropy(op, logits, targets);
  require_shape(d_logits, logits.shape, op);
  const RowStats s = cross_entropy_stats(ctx, logits, targets, d);
  ctx.launch("info_nce", "cross_entropy_backward", Range::linear(d.rows), d_logits, logits, targets,
             s.stats, s.sums, d.rows, d.classes, grad_scale);
}

}  // namespace coamd::ops
