// The register-blocked GEMM for CPU OpenCL devices (kernels/gemm_packed.cl). The kernel multiplies
// an 8-row operand X by a 32-column operand Y; each is read in place where its layout allows and
// packed into panels (into a per-context scratch) where that pays: Y when its 32 values for one k
// are not adjacent, X when it is large and re-read by many column panels. With at most 32 rows
// C^T = B^T A^T is computed so that the large B is X, read in place, unless B is a parameter (its
// packing is cached, below, and the direct product wastes no tile columns). Packing is also a
// step of its own, into a tensor the caller provides (pack_a, pack_b, gemm_packed).
// gemm_strided_batched packs a ParamStore parameter once per update: its packing is cached per
// context and reused while the parameter's version (tensor.h: param_version) is unchanged.
#pragma once

#include <cstddef>

#include "blas/gemm.h"

namespace coamd::gemm_cpu {

constexpr size_t kPanelRows = 8;   // rows of op(A) per panel = rows of a C tile
constexpr size_t kPanelCols = 32;  // columns of op(B) per panel = columns of a C tile

// op(A) or op(B) of `items` batch items in the kernel's panel layout.
struct PackedOperand {
  Tensor data;
  size_t rows = 0;      // m for A, n for B
  size_t depth = 0;     // k
  size_t width = 0;     // rows per panel: kPanelRows for A, kPanelCols for B
  size_t panels = 0;    // ceil(rows / width)
  size_t items = 0;     // batch items packed
  bool shared = false;  // one packed item serves every GEMM of the batch (stride 0)
  size_t item_size() const { return panels * width * depth; }
  size_t item_stride() const { return shared ? 0 : item_size(); }
  size_t size() const { return items * item_size(); }
};

// Layouts of packed op(A) (M x K) and op(B) (K x N) of `batch` items `stride` elements apart;
// stride 0 means one item shared by every GEMM of the batch. data is left empty.
PackedOperand packed_a_layout(const GemmShape& shape, size_t stride_a, size_t batch);
PackedOperand packed_b_layout(const GemmShape& shape, size_t stride_b, size_t batch);

// Packs into `into` (at least layout.size() elements) and returns the layout with data = into.
PackedOperand pack_a(Context& ctx, const GemmShape& shape, const Tensor& a, size_t stride_a,
                     size_t batch, const Tensor& into);
PackedOperand pack_b(Context& ctx, const GemmShape& shape, const Tensor& b, size_t stride_b,
                     size_t batch, const Tensor& into);

// C_i = alpha * A_i B_i + beta * C_i for i < batch from packed operands; C_i at c + i * stride_c.
void gemm_packed(Context& ctx, const GemmShape& shape, float alpha, const PackedOperand& a,
                 const PackedOperand& b, float beta, const Tensor& c, size_t stride_c,
                 size_t batch);

// The packed-parameter cache of a context: packings reused and made (tests, benchmarks).
struct PackCacheStats {
  uint64_t hits = 0;      // packs skipped because the parameter was unchanged
  uint64_t packs = 0;     // parameters packed into the cache (first use or after a write)
  uint64_t declined = 0;  // parameters packed in scratch because the cache was full of warmer ones
  size_t entries = 0;
  size_t bytes = 0;
};
PackCacheStats pack_cache_stats(Context& ctx);

// The most bytes of packings the cache keeps per context: by default a quarter of the device's
// global memory (on a CPU device, the host's), at least 1 GiB; a packing larger than that is
// made in scratch on every call. A set capacity (kAutoPackCacheCapacity restores the default)
// applies to what enters the cache from then on.
constexpr size_t kAutoPackCacheCapacity = ~size_t(0);
constexpr size_t kMinPackCacheBytes = size_t(1) << 30;
void set_pack_cache_capacity(size_t bytes);
size_t pack_cache_capacity(Context& ctx);

// C_i = alpha * op(A_i) op(B_i) + beta * C_i (+ bias[j] on every column j of every C_i unless bias
// is empty); gemm.cpp has checked the operands.
void gemm_strided_batched(Context& ctx, const GemmShape& shape, float alpha, const Tensor& a,
                          size_t stride_a, const Tensor& b, size_t stride_b, float beta,
                          const Tensor& c, size_t stride_c, size_t batch, const Tensor& bias);

}  // namespace coamd::gemm_cpu
