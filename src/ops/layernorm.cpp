#include "ops/layernorm.h"

#include "ops/check.h"

namespace coamd::ops {
namespace {

// LN_WEIGHT, LN_BIAS, LN_ONE_PLUS, LN_ACCUMULATE, LN_SKIP in kernels/layernorm.cl
constexpr int kWeight = 1, kBias = 2, kOnePlus = 4, kAccumulate = 8, kSkip = 16;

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

// The affine terms as the kernels take them: rows of [groups, C] tensors `stride` apart, input
// row r using row r / group_rows. Either tensor may be empty (absent).
struct Affine {
  Tensor weight, bias;
  int groups, group_rows, stride, flags;
};

Affine plain(const char* op, Rows s, const Tensor& weight, const Tensor& bias) {
  if (!weight.empty()) require_shape(weight, {s.cols}, op);
  if (!bias.empty()) require_shape(bias, {s.cols}, op);
  return {weight, bias, 1, s.rows, 0, (weight.empty() ? 0 : kWeight) | (bias.empty() ? 0 : kBias)};
}

// Conditioning rows [B, C], B dividing the number of input rows.
Affine modulation(const char* op, Rows s, const Tensor& scale, const Tensor& shift,
                  int64_t cond_stride) {
  const Tensor& any = scale.empty() ? shift : scale;
  require(!any.empty() && any.rank() == 2 && any.dim(0) > 0 && s.rows % any.dim(0) == 0,
          std::string(op) + ": modulation '" + any.name + "' " + shape_string(any.shape) +
              " must be [B, C] with B dividing the " + std::to_string(s.rows) + " rows");
  const int B = checked_int(op, any.dim(0));
  const int64_t stride = cond_stride == 0 ? s.cols : cond_stride;
  for (const Tensor* t : {&scale, &shift})
    if (!t->empty()) {
      require_shape(*t, {B, s.cols}, op);
      require_strided_rows(op, *t, B, s.cols, stride);
    }
  return {scale, shift, B, s.rows / B, checked_int(op, stride),
          (scale.empty() ? 0 : kWeight | kOnePlus) | (shift.empty() ? 0 : kBias)};
}

void forward(Context& ctx, const char* op, Rows s, const Tensor& out, const Tensor& mean,
             const Tensor& rstd, const Tensor& in, const Affine& a, float eps) {
  require_same_numel(op, out, in);
  require_shape(mean, {s.rows}, op);
  require_shape(rstd, {s.rows}, op);
  // Absent parameters are never read; `in` fills their argument slots.
  ctx.launch("layernorm", "layernorm_forward", Range::linear(s.rows), out, mean, rstd, in,
             a.weight.empty() ? in : a.weight, a.bias.empty() ? in : a.bias, s.rows, s.cols,
             a.group_rows, a.stride, eps, a.flags);
}

// `a` holds the forward's factor (its bias is not read); `d` the gradients of the affine terms.
void backward(Context& ctx, const char* op, Rows s, const Tensor& d_in, const Affine& d,
              const Tensor& d_out, const Tensor& in, const Tensor& mean, const Tensor& rstd,
              const Affine& a, const Tensor& d_skip) {
  require_same_numel(op, d_in, in);
  if (!d_skip.empty()) require_same_numel(op, d_skip, in);
  require_same_numel(op, d_out, in);
  require_shape(mean, {s.rows}, op);
  require_shape(rstd, {s.rows}, op);
  ctx.launch("layernorm", "layernorm_backward", Range::linear(s.rows), d_in,
             d_skip.empty() ? in : d_skip, d_out, in, mean, rstd, a.weight.empty() ? in : a.weight,
             s.rows, s.cols, a.group_rows, a.stride,
             (a.flags & (kWeight | kOnePlus)) | (d_skip.empty() ? 0 : kSkip));
  if ((d.flags & (kWeight | kBias)) == 0) return;
  // Few work-items (one per group and 16 columns), each a long loop: small work-groups spread
  // them over all compute units.
  ctx.launch("layernorm", "layernorm_backward_params",
             Range::linear(size_t(d.groups) * ((s.cols + 15) / 16), 4),
             d.weight.empty() ? d.bias : d.weight, d.bias.empty() ? d.weight : d.bias, d_out, in,
             mean, rstd, d.groups, d.group_rows, s.cols, d.stride, d.flags);
}

}  // namespace

void layernorm_forward(Context& ctx, const Tensor& out, const Tensor& mean, const Tensor& rstd,
                       const Tensor& in, const Tensor& weight, const Tensor& bias, float eps) {
  const char* op = "layernorm_forward";
  const Rows s = rows_of(op, in);
  forward(ctx, op, s, out, mean, rstd, in, plain(op, s, weight, bias), eps);
}

void layernorm_forward(Context& ctx, const Tensor& out, const Tensor& mean, const Tensor& rstd,
                       const Tensor& in, const Modulation& mod, float eps) {
  const char* op = "layernorm_forward (modulated)";
  const Rows s = rows_of(op, in);
  require(!mod.shift.empty() && !mod.scale.empty(),
          std::string(op) + ": needs both shift and scale");
  forward(ctx, op, s, out, mean, rstd, in, modulation(op, s, mod.scale, mod.shift, mod.cond_stride),
          eps);
}

void layernorm_backward(Context& ctx, const Tensor& d_in, const Tensor& d_weight,
                        const Tensor& d_bias, const Tensor& d_out, const Tensor& in,
                        const Tensor& mean, const Tensor& rstd, const Tensor& weight) {
  const char* op = "layernorm_backward";
  const Rows s = rows_of(op, in);
  require(d_weight.empty() || !weight.empty(), std::string(op) + ": d_weight '" + d_weight.name +
                                                   "' given for a layernorm without weight");
  Affine d = plain(op, s, d_weight, d_bias);
  d.flags |= kAccumulate;
  backward(ctx, op, s, d_in, d, d_out, in, mean, rstd, plain(op, s, weight, Tensor()), Tensor());
}

void layernorm_backward(Context& ctx, const Tensor& d_in, const Modulation& d_mod,
                        const Tensor& d_out, const Tensor& in, const Tensor& mean,
                        const Tensor& rstd, const Modulation& mod, const Tensor& d_skip) {
  const char* op = "layernorm_backward (modulated)";
  const Rows s = rows_of(op, in);
  require(!mod.scale.empty(), std::string(op) + ": needs the forward's scale");
  const Affine a = modulation(op, s, mod.scale, Tensor(), mod.cond_stride);
  Affine d{Tensor(), Tensor(), a.groups, a.group_rows, 0, 0};
  if (!d_mod.scale.empty() || !d_mod.shift.empty()) {
    d = modulation(op, s, d_mod.scale, d_mod.shift, d_mod.cond_stride);
    require(d.groups == a.groups, std::string(op) + ": the gradients' conditioning has " +
                                      std::to_string(d.groups) + " rows, the scale " +
                                      std::to_string(a.groups));
  }
  backward(ctx, op, s, d_in, d, d_out, in, mean, rstd, a, d_skip);
}

}  // namespace coamd::ops
