// The only place GEMMs are issued. Row-major: C = alpha * op(A) * op(B) + beta * C, where op(A) is
// M x K and op(B) is K x N; lda/ldb/ldc are the row strides of A, B and C as stored. beta = 1
// accumulates (parameter gradients); beta = 0 ignores C's previous contents. Offsets come from the
// tensors. Which implementation runs is chosen per device (blas/gemm_select.h).
#pragma once

#include <cstddef>

#include "blas/gemm_select.h"
#include "runtime/context.h"

namespace coamd {

enum class Trans { no, yes };

struct GemmShape {
  Trans trans_a = Trans::no;
  Trans trans_b = Trans::no;
  size_t m = 0, n = 0, k = 0;
  size_t lda = 0, ldb = 0, ldc = 0;
};

// Leading dimensions of dense row-major operands of the given shape.
GemmShape dense_gemm(Trans trans_a, Trans trans_b, size_t m, size_t n, size_t k);

// bias (N elements, or empty for none) is added to every row of C: C = alpha * op(A) op(B) + bias,
// fused into the packed kernel's store (CLBlast: broadcast into C, then beta = 1). It needs
// beta = 0.
void gemm(Context& ctx, const GemmShape& shape, float alpha, const Tensor& a, const Tensor& b,
          float beta, const Tensor& c, const Tensor& bias = Tensor());

// `batch` independent GEMMs; operand i starts at offset + i * stride (elements). Strides must be
// non-zero for C (CLBlast issue 578: c_stride = 0 gives wrong results).
void gemm_strided_batched(Context& ctx, const GemmShape& shape, float alpha, const Tensor& a,
                          size_t stride_a, const Tensor& b, size_t stride_b, float beta,
                          const Tensor& c, size_t stride_c, size_t batch);

// The same on an explicitly chosen backend; gemm() and gemm_strided_batched() use
// select_gemm_backend(ctx). Tests and benchmarks run both backends side by side.
void gemm_on(GemmBackend backend, Context& ctx, const GemmShape& shape, float alpha,
             const Tensor& a, const Tensor& b, float beta, const Tensor& c,
             const Tensor& bias = Tensor());
void gemm_strided_batched_on(GemmBackend backend, Context& ctx, const GemmShape& shape, float alpha,
                             const Tensor& a, size_t stride_a, const Tensor& b, size_t stride_b,
                             float beta, const Tensor& c, size_t stride_c, size_t batch);

}  // namespace coamd
