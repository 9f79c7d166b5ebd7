#include "ops/layernorm.h"

#include "ops/check.h"

namespace coamd::ops {
namespace {

constexpr int kWeight = 1, kBias = 2;  // LN_WEIGHT, LN_BIAS in kernels/layernorm.cl

struct Rows {
  int rows, cols;
};

Rows rows_of(const char* op, const Tensor& in) {
  require(in.rank() >= 1 && in.dim(-1) > 0, std::string(op) + ": tensor '" + in.name + "' " +
                                                shape_string(in.shape) +
                                                " needs a non-empty last dimension");
  const int cols = checked_int(op, in.dim(-1));
  return {checked_int(op, in.numel() / cols), cols};
}

}  // namespace

void layernorm_forward(Context& ctx, const Tensor& out, const Tensor& mean, const Tensor& rstd,
                       const Tensor& in, const Tensor& weight, const Tensor& bias, float eps) {
  const char* op = "layernorm_forward";
  const Rows s = rows_of(op, in);
  require_same_numel(op, out, in);
  require_shape(mean, {s.rows}, op);
  require_shape(rstd, {s.rows}, op);
  if (!weight.empty()) require_shape(weight, {s.cols}, op);
  if (!bias.empty()) require_shape(bias, {s.cols}, op);
  const int flags = (weight.empty() ? 0 : kWeight) | (bias.empty() ? 0 : kBias);
  // Absent parameters are never read; `in` fills their argument slots.
  ctx.launch("layernorm", "layernorm_forward", Range::linear(s.rows), out, mean, rstd, in,
             weight.empty() ? in : weight, bias.empty() ? in : bias, s.rows, s.cols, eps, flags);
}

void layernorm_backward(Context& ctx, const Tensor& d_in, const Tensor& d_weight,
                        const Tensor& d_bias, const Tensor& d_out, const Tensor& in,
                        const Tensor& mean, const Tensor& rstd, const Tensor& weight) {
  const char* op = "layernorm_backward";
  const Rows s = rows_of(op, in);
  require_same_numel(op, d_in, in);
  require_same_numel(op, d_out, in);
  require_shape(mean, {s.rows}, op);
  require_shape(rstd, {s.rows}, op);
  if (!weight.empty()) require_shape(weight, {s.cols}, op);
  if (!d_weight.empty()) {
    require(!weight.empty(), std::string(op) + ": d_weight '" + d_weight.name +
                                 "' given for a layernorm without weight");
    require_shape(d_weight, {s.cols}, op);
  }
  if (!d_bias.empty()) require_shape(d_bias, {s.cols}, op);
  ctx.launch("layernorm", "layernorm_backward", Range::linear(s.rows), d_in, d_out, in, mean, rstd,
             weight.empty() ? in : weight, s.rows, s.cols, weight.empty() ? 0 : kWeight);
  const int param_flags = (d_weight.empty() ? 0 : kWeight) | (d_bias.empty() ? 0 : kBias);
  if (param_flags != 0)
    // Few work-items (one per 16 columns), each a long loop: small work-groups spread them over
    // all compute units.
    ctx.launch("layernorm", "layernorm_backward_params", Range::linear((s.cols + 15) / 16, 4),
               d_weight.empty() ? d_bias : d_weight, d_bias.empty() ? d_weight : d_bias, d_out, in,
               mean, rstd, s.rows, s.cols, param_flags);
}

}  // namespace coamd::ops
