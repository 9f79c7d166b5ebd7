#include "ops/linear.h"

#include <string>

#include "blas/gemm.h"
#include "ops/check.h"
#include "ops/reduce.h"

namespace coamd::ops {
namespace {

struct LinearDims {
  int rows, in_f, out_f;
};

void require_features(const char* op, const Tensor& t, int64_t features, const char* what) {
  if (t.rank() < 1 || t.dim(-1) != features)
    fail(Status::invalid_argument, std::string(op) + ": tensor '" + t.name + "' " +
                                       shape_string(t.shape) + " must end in " + what + " = " +
                                       std::to_string(features));
}

// Checks every tensor against the weight and returns the sizes; `out` is y or dy, `in` x or dx.
LinearDims check_linear(const char* op, const Tensor& out, const Tensor& in, const Tensor& weight) {
  if (weight.rank() != 2)
    fail(Status::invalid_argument, std::string(op) + ": weight '" + weight.name + "' " +
                                       shape_string(weight.shape) + " must be [out, in]");
  const int64_t out_f = weight.dim(0), in_f = weight.dim(1);
  require_features(op, in, in_f, "in_features");
  require_features(op, out, out_f, "out_features");
  const int64_t rows = in.numel() / in_f;
  if (out.numel() / out_f != rows)
    fail(Status::invalid_argument, std::string(op) + ": tensor '" + out.name + "' " +
                                       shape_string(out.shape) + " and tensor '" + in.name + "' " +
                                       shape_string(in.shape) + " differ in rows");
  return {checked_int(op, rows), checked_int(op, in_f), checked_int(op, out_f)};
}

void require_param_grad(const char* op, const Tensor& grad, const Shape& shape) {
  if (!grad.empty()) require_shape(grad, shape, op);
}

}  // namespace

void linear_forward(Context& ctx, const Tensor& out, const Tensor& in, const Tensor& weight,
                    const Tensor& bias) {
  const char* op = "linear_forward";
  const LinearDims d = check_linear(op, out, in, weight);
  if (!bias.empty()) require_shape(bias, {d.out_f}, op);
  if (d.rows == 0) return;
  gemm(ctx, dense_gemm(Trans::no, Trans::yes, d.rows, d.out_f, d.in_f), 1.0f, in, weight, 0.0f,
       out, bias);
}

void linear_backward(Context& ctx, const Tensor& d_in, const Tensor& d_weight, const Tensor& d_bias,
                     const Tensor& d_out, const Tensor& in, const Tensor& weight) {
  const char* op = "linear_backward";
  const LinearDims d = check_linear(op, d_out, in, weight);
  if (!d_in.empty()) require_shape(d_in, in.shape, op);
  require_param_grad(op, d_weight, weight.shape);
  require_param_grad(op, d_bias, {d.out_f});
  if (d.rows == 0) return;
  if (!d_weight.empty())
    gemm(ctx, dense_gemm(Trans::yes, Trans::no, d.out_f, d.in_f, d.rows), 1.0f, d_out, in, 1.0f,
         d_weight);
  if (!d_bias.empty()) column_sums(ctx, d_bias, d_out, d.rows, d.out_f, true);
  if (!d_in.empty())
    gemm(ctx, dense_gemm(Trans::no, Trans::no, d.rows, d.in_f, d.out_f), 1.0f, d_out, weight, 0.0f,
         d_in);
}

}  // namespace coamd::ops
