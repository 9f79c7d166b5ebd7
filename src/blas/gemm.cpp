#include "blas/gemm.h"

#include <clblast.h>

#include <string>

#include "blas/clblast_tuning.h"
#include "blas/gemm_cpu.h"

namespace coamd {
namespace {

clblast::Transpose to_clblast(Trans t) {
  return t == Trans::yes ? clblast::Transpose::kYes : clblast::Transpose::kNo;
}

std::string describe(const GemmShape& s, const Tensor& a, const Tensor& b, const Tensor& c) {
  return "M=" + std::to_string(s.m) + " N=" + std::to_string(s.n) + " K=" + std::to_string(s.k) +
         " lda=" + std::to_string(s.lda) + " ldb=" + std::to_string(s.ldb) +
         " ldc=" + std::to_string(s.ldc) + " A='" + a.name + "' B='" + b.name + "' C='" + c.name +
         "'";
}

// Extent, in elements, that a row-major operand of rows x cols with row stride ld touches.
size_t extent(size_t rows, size_t cols, size_t ld) {
  return rows == 0 ? 0 : (rows - 1) * ld + cols;
}

void check_operands(const GemmShape& s, const Tensor& a, const Tensor& b, const Tensor& c,
                    size_t batch, size_t stride_a, size_t stride_b, size_t stride_c) {
  const size_t a_rows = s.trans_a == Trans::no ? s.m : s.k;
  const size_t a_cols = s.trans_a == Trans::no ? s.k : s.m;
  const size_t b_rows = s.trans_b == Trans::no ? s.k : s.n;
  const size_t b_cols = s.trans_b == Trans::no ? s.n : s.k;
  auto check = [&](const Tensor& t, size_t rows, size_t cols, size_t ld, size_t stride,
                   const char* which) {
    if (ld < cols)
      fail(Status::invalid_argument, std::string("gemm: leading dimension of ") + which +
                                         " is smaller than its row: " + describe(s, a, b, c));
    const size_t need = (batch - 1) * stride + extent(rows, cols, ld);
    if (batch > 0 && need > static_cast<size_t>(t.numel()))
      fail(Status::invalid_argument,
           std::string("gemm: operand ") + which + " ('" + t.name + "' " + shape_string(t.shape) +
               ") is smaller than " + std::to_string(need) + " elements: " + describe(s, a, b, c));
  };
  check(a, a_rows, a_cols, s.lda, stride_a, "A");
  check(b, b_rows, b_cols, s.ldb, stride_b, "B");
  check(c, s.m, s.n, s.ldc, stride_c, "C");
}

void check_bias(const GemmShape& s, float beta, const Tensor& bias, const Tensor& c) {
  if (bias.empty()) return;
  if (static_cast<size_t>(bias.numel()) != s.n || beta != 0.0f)
    fail(Status::invalid_argument, "gemm: bias '" + bias.name + "' " + shape_string(bias.shape) +
                                       " must have N = " + std::to_string(s.n) +
                                       " elements and beta must be 0 (C '" + c.name + "')");
}

void check_status(clblast::StatusCode status, const char* routine, const std::string& what) {
  if (status == clblast::StatusCode::kSuccess) return;
  const int code = static_cast<int>(status);
  if (code <= 0 && code > -1000) check_cl(code, routine, what);  // an OpenCL error code
  fail(Status::opencl_error,
       std::string(routine) + " failed with " + clblast_status_name(code) + ": " + what);
}

// Records CLBlast's event when profiling, then drops our reference.
void keep_event(Context& ctx, cl_event event, const char* label) {
  if (event == nullptr) return;
  if (ctx.profiling()) ctx.record_event(label, cl::Event(event, true));
  clReleaseEvent(event);
}

}  // namespace

GemmShape dense_gemm(Trans trans_a, Trans trans_b, size_t m, size_t n, size_t k) {
  GemmShape s;
  s.trans_a = trans_a;
  s.trans_b = trans_b;
  s.m = m;
  s.n = n;
  s.k = k;
  s.lda = trans_a == Trans::no ? k : m;
  s.ldb = trans_b == Trans::no ? n : k;
  s.ldc = n;
  return s;
}

void gemm(Context& ctx, const GemmShape& s, float alpha, const Tensor& a, const Tensor& b,
          float beta, const Tensor& c, const Tensor& bias) {
  gemm_on(select_gemm_backend(ctx), ctx, s, alpha, a, b, beta, c, bias);
}

void gemm_strided_batched(Context& ctx, const GemmShape& s, float alpha, const Tensor& a,
                          size_t stride_a, const Tensor& b, size_t stride_b, float beta,
                          const Tensor& c, size_t stride_c, size_t batch) {
  gemm_strided_batched_on(select_gemm_backend(ctx), ctx, s, alpha, a, stride_a, b, stride_b, beta,
                          c, stride_c, batch);
}

void gemm_on(GemmBackend backend, Context& ctx, const GemmShape& s, float alpha, const Tensor& a,
             const Tensor& b, float beta, const Tensor& c, const Tensor& bias) {
  check_operands(s, a, b, c, 1, 0, 0, 0);
  check_bias(s, beta, bias, c);
  if (s.m == 0 || s.n == 0) return;
  ctx.count_gemm_flops(2 * s.m * s.n * s.k);
  if (backend == GemmBackend::packed) {
    gemm_cpu::gemm_strided_batched(ctx, s, alpha, a, 0, b, 0, beta, c, 0, 1, bias);
    return;
  }
  if (!bias.empty()) {  // CLBlast has no epilogue: C = bias, then accumulate onto it
    ctx.launch("gemm", "gemm_bias_broadcast", Range::linear(s.m), c, bias, static_cast<int>(s.m),
               static_cast<int>(s.n), static_cast<int>(s.ldc));
    beta = 1.0f;
  }
  ensure_clblast_tuning(ctx);  // shipped or COAMD_CLBLAST_TUNING parameters, once per device
  mark_written(c);  // CLBlast writes C without Context::launch (tensor.h: packed-weight cache)
  cl_event event = nullptr;
  auto status =
      clblast::Gemm<float>(clblast::Layout::kRowMajor, to_clblast(s.trans_a), to_clblast(s.trans_b),
                           s.m, s.n, s.k, alpha, a.buffer(), a.offset, s.lda, b.buffer(), b.offset,
                           s.ldb, beta, c.buffer(), c.offset, s.ldc, &ctx.queue()(), &event);
  check_status(status, "clblast::Gemm", describe(s, a, b, c));
  keep_event(ctx, event, "gemm");
}

void gemm_strided_batched_on(GemmBackend backend, Context& ctx, const GemmShape& s, float alpha,
                             const Tensor& a, size_t stride_a, const Tensor& b, size_t stride_b,
                             float beta, const Tensor& c, size_t stride_c, size_t batch) {
  if (batch > 1 && stride_c == 0)
    fail(Status::invalid_argument, "gemm_strided_batched: stride of C must be non-zero");
  check_operands(s, a, b, c, batch, stride_a, stride_b, stride_c);
  if (s.m == 0 || s.n == 0 || batch == 0) return;
  ctx.count_gemm_flops(2 * s.m * s.n * s.k * batch);
  if (backend == GemmBackend::packed) {
    gemm_cpu::gemm_strided_batched(ctx, s, alpha, a, stride_a, b, stride_b, beta, c, stride_c,
                                   batch, Tensor());
    return;
  }
  ensure_clblast_tuning(ctx);  // shipped or COAMD_CLBLAST_TUNING parameters, once per device
  mark_written(c);  // CLBlast writes C without Context::launch (tensor.h: packed-weight cache)
  cl_event event = nullptr;
  auto status = clblast::GemmStridedBatched<float>(
      clblast::Layout::kRowMajor, to_clblast(s.trans_a), to_clblast(s.trans_b), s.m, s.n, s.k,
      alpha, a.buffer(), a.offset, s.lda, stride_a, b.buffer(), b.offset, s.ldb, stride_b, beta,
      c.buffer(), c.offset, s.ldc, stride_c, batch, &ctx.queue()(), &event);
  check_status(status, "clblast::GemmStridedBatched",
               describe(s, a, b, c) + " batch=" + std::to_string(batch));
  keep_event(ctx, event, "gemm_strided_batched");
}

}  // namespace coamd
