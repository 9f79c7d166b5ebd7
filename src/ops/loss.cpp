#include "ops/loss.h"

#include <string>

#include "ops/check.h"
#include "ops/reduce.h"

namespace coamd::ops {
namespace {

// First-stage work-items of the forward: at most this many partial pairs for the second stage.
constexpr int kMaxParts = 1024;

struct RegressionDims {
  int rows, cols;
};

RegressionDims check_regression(const char* op, const Tensor& pred, const Tensor& target,
                                const Tensor& mask, float beta) {
  require(pred.rank() >= 1 && pred.dim(-1) >= 1, std::string(op) + ": tensor '" + pred.name + "' " +
                                                     shape_string(pred.shape) + " has no channels");
  require_shape(target, pred.shape, op);
  const int cols = checked_int(op, pred.dim(-1));
  const int rows = checked_int(op, pred.numel() / cols);
  if (!mask.empty())
    require(mask.numel() == rows, std::string(op) + ": mask '" + mask.name + "' " +
                                      shape_string(mask.shape) + " needs one element per row (" +
                                      std::to_string(rows) + ")");
  require(beta >= 0.0f, std::string(op) + ": beta must be >= 0, got " + std::to_string(beta));
  return {rows, cols};
}

int kind_index(Regression kind) { return static_cast<int>(kind); }

}  // namespace

const char* regression_name(Regression r) {
  switch (r) {
    case Regression::l1:
      return "l1";
    case Regression::smooth_l1:
      return "smooth_l1";
    case Regression::mse:
      return "mse";
  }
  return "unknown";
}

void regression_loss_forward(Context& ctx, Regression kind, const Tensor& loss, const Tensor& pred,
                             const Tensor& target, const Tensor& mask, float beta) {
  const char* op = "regression_loss_forward";
  const RegressionDims d = check_regression(op, pred, target, mask, beta);
  require(loss.numel() == 1, std::string(op) + ": loss '" + loss.name + "' " +
                                 shape_string(loss.shape) + " must have one element");
  const int rows_per_item = (d.rows + kMaxParts - 1) / kMaxParts;
  const int parts = d.rows == 0 ? 1 : (d.rows + rows_per_item - 1) / rows_per_item;
  const Tensor partial = make_tensor(ctx, {2 * parts}, "regression loss partials");
  if (d.rows == 0) fill(ctx, partial, 0.0f);
  const int has_mask = mask.empty() ? 0 : 1;
  ctx.launch("loss", "regression_loss_partials", Range::linear(parts), partial, pred, target,
             has_mask ? mask : pred, has_mask, d.rows, d.cols, rows_per_item, kind_index(kind),
             beta);
  ctx.launch("loss", "regression_loss_finish", Range::linear(1), loss, partial, parts, d.cols);
}

void regression_loss_backward(Context& ctx, Regression kind, const Tensor& d_pred,
                              const Tensor& pred, const Tensor& target, const Tensor& mask,
                              float beta, float grad_scale) {
  const char* op = "regression_loss_backward";
  const RegressionDims d = check_regression(op, pred, target, mask, beta);
  require_shape(d_pred, pred.shape, op);
  if (d.rows == 0) return;
  const int has_mask = mask.empty() ? 0 : 1;
  Tensor mask_total = pred;  // a placeholder argument when there is no mask
  if (has_mask) {
    mask_total = make_tensor(ctx, {1}, "mask total");
    column_sums(ctx, mask_total, mask.reshaped({d.rows}), d.rows, 1, false);
  }
  ctx.launch("loss", "regression_loss_backward", Range::linear(d.rows), d_pred, pred, target,
             has_mask ? mask : pred, mask_total, has_mask, d.rows, d.cols, kind_index(kind), beta,
             grad_scale);
}

}  // namespace coamd::ops
