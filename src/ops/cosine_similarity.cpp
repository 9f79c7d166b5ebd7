#include "ops/cosine_similarity.h"

#include "blas/gemm.h"
#include "ops/check.h"
#include "ops/l2_normalize.h"

namespace coamd::ops {
namespace {

struct Dims {
  int64_t N, M, D;
};

Dims check(const char* op, const Tensor& sims, const Tensor& a, const Tensor& b) {
  require(a.rank() == 2 && b.rank() == 2 && a.dim(1) == b.dim(1),
          std::string(op) + ": tensors '" + a.name + "' " + shape_string(a.shape) + " and '" +
              b.name + "' " + shape_string(b.shape) + " must be [N, D] and [M, D]");
  const Dims d{a.dim(0), b.dim(0), a.dim(1)};
  require_shape(sims, {d.N, d.M}, op);
  return d;
}

}  // namespace

void cosine_similarity_forward(Context& ctx, const Tensor& out, const Tensor& a_normalized,
                               const Tensor& b_normalized, const Tensor& a_norm,
                               const Tensor& b_norm, const Tensor& a, const Tensor& b, float eps) {
  const char* op = "cosine_similarity_forward";
  const Dims d = check(op, out, a, b);
  require_shape(a_normalized, a.shape, op);
  require_shape(b_normalized, b.shape, op);
  l2_normalize_forward(ctx, a_normalized, a_norm, a, eps);
  l2_normalize_forward(ctx, b_normalized, b_norm, b, eps);
  gemm(ctx, dense_gemm(Trans::no, Trans::yes, d.N, d.M, d.D), 1.0f, a_normalized, b_normalized,
       0.0f, out);
}

void cosine_similarity_backward(Context& ctx, const Tensor& d_a, const Tensor& d_b,
                                const Tensor& d_out, const Tensor& a_normalized,
                                const Tensor& b_normalized, const Tensor& a_norm,
                                const Tensor& b_norm) {
  const char* op = "cosine_similarity_backward";
  const Dims d = check(op, d_out, a_normalized, b_normalized);
  require_shape(d_a, a_normalized.shape, op);
  require_shape(d_b, b_normalized.shape, op);
  // Gradients with respect to the normalised rows, then through the normalisation in place.
  gemm(ctx, dense_gemm(Trans::no, Trans::no, d.N, d.D, d.M), 1.0f, d_out, b_normalized, 0.0f, d_a);
  gemm(ctx, dense_gemm(Trans::yes, Trans::no, d.M, d.D, d.N), 1.0f, d_out, a_normalized, 0.0f, d_b);
  l2_normalize_backward(ctx, d_a, d_a, a_normalized, a_norm);
  l2_normalize_backward(ctx, d_b, d_b, b_normalized, b_norm);
}

}  // namespace coamd::ops
