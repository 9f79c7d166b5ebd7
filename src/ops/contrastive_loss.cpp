#include "ops/contrastive_loss.h"

#include <string>

#include "ops/check.h"

namespace coamd::ops {
namespace {

struct PairDims {
  int rows, cols;
};

PairDims check_pairs(const char* op, const Tensor& text, const Tensor& motion, int shift, float margin) {
  require(text.rank() == 2, std::string(op) + ": text '" + text.name + "' " + shape_string(text.shape) +
                                " must be [B, E]");
  require_shape(motion, text.shape, op);
  const int rows = checked_int(op, text.dim(0)), cols = checked_int(op, text.dim(1));
  require(rows >= 2, std::string(op) + ": needs at least 2 pairs for a mismatched one, got " +
                         std::to_string(rows));
  require(shift >= 1 && shift < rows, std::string(op) + ": shift " + std::to_string(shift) +
                                          " outside [1, " + std::to_string(rows) + ")");
  require(margin > 0.0f, std::string(op) + ": margin must be positive, got " + std::to_string(margin));
  return {rows, cols};
}

}  // namespace

void contrastive_loss_forward(Context& ctx, const Tensor& matched, const Tensor& mismatched,
                              const Tensor& text, const Tensor& motion, int shift, float margin) {
  const char* op = "contrastive_loss_forward";
  const PairDims d = check_pairs(op, text, motion, shift, margin);
  for (const Tensor* t : {&matched, &mismatched})
    require(t->numel() == 1, std::string(op) + ": loss '" + t->name + "' " + shape_string(t->shape) +
                                 " must have one element");
  const Tensor partial = make_tensor(ctx, {2 * d.rows}, "contrastive loss rows");
  ctx.launch("contrastive_loss", "contrastive_loss_rows", Range::linear(d.rows), partial, text, motion,
             d.rows, d.cols, shift, margin);
  ctx.launch("contrastive_loss", "contrastive_loss_finish", Range::linear(1), matched, mismatched, partial,
             d.rows);
}

void contrastive_loss_backward(Context& ctx, const Tensor& d_text, const Tensor& d_motion,
                               const Tensor& text, const Tensor& motion, int shift, float margin,
                               float grad_scale) {
  const char* op = "contrastive_loss_backward";
  const PairDims d = check_pairs(op, text, motion, shift, margin);
  require_shape(d_text, text.shape, op);
  require_shape(d_motion, text.shape, op);
  ctx.launch("contrastive_loss", "contrastive_loss_backward", Range::linear(d.rows), d_text, d_motion,
             text, motion, d.rows, d.cols, shift, margin, grad_scale / static_cast<float>(d.rows));
}

}  // namespace coamd::ops
