#include "blas/gemm_cpu.h"

#include <algorithm>
#include <map>
#include <mutex>
#include <string>

#include "ops/check.h"

namespace coamd::gemm_cpu {
namespace {

// K per launch: a block of every packed panel (8 x 256 and 32 x 256 floats) stays in L2 while
// all tiles pass over it, and C is read and written once per block.
constexpr size_t kDepthBlock = 256;

// op(A) items of at most this many elements (256 KiB) are read in place: they stay in cache
// anyway, and packing them would cost as much as the product (attention's 49 x 64 heads).
constexpr size_t kInPlaceA = 64 * 1024;

// With at most this many rows of op(A) (one B panel), C^T = B^T A^T is computed instead, so that
// the large op(B) is read in place rather than packed (32 x 1024 x 6144 spends half its time
// packing B otherwise).
constexpr size_t kSwapRows = 32;

// Depth of p handled by one work-item of the packing kernels (PACK_DEPTH in the kernel).
constexpr size_t kPackDepth = 16;

size_t ceil_div(size_t a, size_t b) { return (a + b - 1) / b; }

int as_int(size_t n) { return ops::checked_int("gemm", static_cast<int64_t>(n)); }

// Row and column strides of op(X) for a row-major X with leading dimension ld.
struct Strides {
  size_t rs, cs;
};
Strides op_strides(Trans t, size_t ld) { return t == Trans::yes ? Strides{1, ld} : Strides{ld, 1}; }

PackedOperand layout(size_t rows, size_t depth, size_t width, size_t stride, size_t batch) {
  PackedOperand p;
  p.rows = rows;
  p.depth = depth;
  p.width = width;
  p.panels = ceil_div(rows, width);
  p.shared = stride == 0;
  p.items = p.shared ? 1 : batch;
  return p;
}

// X is rows x depth with X(i, p) at x[i * rs + p * cs]: op(A) itself, or op(B) transposed. One
// of the strides is 1 (GEMM operands are row-major), which picks the packing kernel.
PackedOperand pack(Context& ctx, PackedOperand p, const Tensor& x, size_t rs, size_t cs,
                   size_t stride, const Tensor& into) {
  if (static_cast<size_t>(into.numel()) < p.size())
    fail(Status::invalid_argument, "gemm pack: tensor '" + into.name + "' " +
                                       shape_string(into.shape) + " is smaller than the " +
                                       std::to_string(p.size()) + " elements packed '" + x.name +
                                       "' needs");
  p.data = into;
  if (p.size() == 0) return p;
  const size_t panel_rows = static_cast<size_t>(as_int(p.panels * p.items));
  const size_t chunks = ceil_div(p.depth, kPackDepth);
  const Range range =
      rs == 1 ? Range::grid(panel_rows, chunks, 16, 1) : Range::grid(chunks, panel_rows, 16, 1);
  ctx.launch("gemm_packed", rs == 1 ? "gemm_pack_copy" : "gemm_pack_transpose", range, p.data, x,
             as_int(p.rows), as_int(p.depth), as_int(rs == 1 ? cs : rs), as_int(p.width),
             as_int(p.panels), as_int(p.items), static_cast<uint64_t>(stride),
             static_cast<uint64_t>(p.item_stride()));
  return p;
}

// Scratch for the packed operands of gemm_strided_batched, two slots per OpenCL context, grown on
// demand: a fresh buffer per call costs a page fault per 4 KiB touched (about a tenth of a large
// GEMM on PoCL). Reuse is safe because a Context has one in-order queue. Entries hold a
// reference to their cl::Context, so a context's handle is never reused while its entry exists;
// the scratch lives until the process ends.
Tensor scratch(Context& ctx, int slot, size_t elements) {
  struct Entry {
    cl::Context context;
    Tensor slots[2];
  };
  static std::mutex mutex;
  static std::map<cl_context, Entry> entries;
  std::lock_guard<std::mutex> lock(mutex);
  Entry& e = entries[ctx.cl_context()()];
  e.context = ctx.cl_context();
  Tensor& t = e.slots[slot];
  const size_t have = t.empty() ? 0 : static_cast<size_t>(t.numel());
  if (have < std::max<size_t>(elements, 1))
    t = make_tensor(ctx, {static_cast<int64_t>(std::max<size_t>(elements, 1))},
                    slot == 0 ? "gemm scratch A" : "gemm scratch B");
  return t;
}

}  // namespace

PackedOperand packed_a_layout(const GemmShape& s, size_t stride_a, size_t batch) {
  return layout(s.m, s.k, kPanelRows, stride_a, batch);
}

PackedOperand packed_b_layout(const GemmShape& s, size_t stride_b, size_t batch) {
  return layout(s.n, s.k, kPanelCols, stride_b, batch);
}

PackedOperand pack_a(Context& ctx, const GemmShape& s, const Tensor& a, size_t stride_a,
                     size_t batch, const Tensor& into) {
  const Strides x = op_strides(s.trans_a, s.lda);
  return pack(ctx, packed_a_layout(s, stride_a, batch), a, x.rs, x.cs, stride_a, into);
}

PackedOperand pack_b(Context& ctx, const GemmShape& s, const Tensor& b, size_t stride_b,
                     size_t batch, const Tensor& into) {
  const Strides x = op_strides(s.trans_b, s.ldb);  // of op(B); the packed matrix is its transpose
  return pack(ctx, packed_b_layout(s, stride_b, batch), b, x.cs, x.rs, stride_b, into);
}

namespace {

// A as the tile kernel reads it: packed panels, or op(A)(i, p) at data[i * x.rs + p * x.cs].
struct TileA {
  Tensor data;
  bool packed;
  Strides x;
  size_t item_stride;
};

// The m x n product of depth k, element (i, j) to c[i * cx.rs + j * cx.cs].
void tiles(Context& ctx, size_t m, size_t n, size_t k, float alpha, const TileA& a,
           const PackedOperand& b, float beta, const Tensor& c, Strides cx, size_t stride_c,
           size_t batch) {
  const size_t a_panels = ceil_div(m, kPanelRows);
  // Stream the operand whose K-block is smaller (it stays in L2); the other's panel stays in L1.
  const bool a_fast = m < n;
  const size_t fast = a_fast ? a_panels : b.panels;
  const size_t slow = static_cast<size_t>(as_int((a_fast ? b.panels : a_panels) * batch));
  // K = 0 still runs one (empty) block: C = beta * C.
  for (size_t k0 = 0; k0 == 0 || k0 < k; k0 += kDepthBlock) {
    const int kb = as_int(std::min(kDepthBlock, k - k0));
    ctx.launch("gemm_packed", "gemm_packed_tile", Range::grid(fast, slow, 1, 1), c, a.data, b.data,
               as_int(m), as_int(n), as_int(k), as_int(k0), kb, as_int(cx.rs), as_int(cx.cs),
               as_int(a_panels), as_int(b.panels), as_int(batch), static_cast<int>(a_fast),
               static_cast<int>(a.packed), as_int(a.x.rs), as_int(a.x.cs),
               static_cast<uint64_t>(stride_c), static_cast<uint64_t>(a.item_stride),
               static_cast<uint64_t>(b.item_stride()), alpha, k0 == 0 ? beta : 1.0f);
  }
}

}  // namespace

void gemm_packed(Context& ctx, const GemmShape& s, float alpha, const PackedOperand& a,
                 const PackedOperand& b, float beta, const Tensor& c, size_t stride_c,
                 size_t batch) {
  require(a.width == kPanelRows && b.width == kPanelCols && a.rows == s.m && b.rows == s.n &&
              a.depth == s.k && b.depth == s.k,
          "gemm_packed: packed operands do not match the shape of C '" + c.name + "'");
  require((a.shared || batch <= a.items) && (b.shared || batch <= b.items),
          "gemm_packed: packed operands hold fewer items than the batch of C '" + c.name + "'");
  if (s.m == 0 || s.n == 0 || batch == 0) return;
  tiles(ctx, s.m, s.n, s.k, alpha, {a.data, true, {1, kPanelRows}, a.item_stride()}, b, beta, c,
        {s.ldc, 1}, stride_c, batch);
}

void gemm_strided_batched(Context& ctx, const GemmShape& s, float alpha, const Tensor& a,
                          size_t stride_a, const Tensor& b, size_t stride_b, float beta,
                          const Tensor& c, size_t stride_c, size_t batch) {
  const Strides xa = op_strides(s.trans_a, s.lda), xb = op_strides(s.trans_b, s.ldb);
  if (s.m <= kSwapRows && s.n > s.m) {
    // C^T = op(B)^T op(A)^T: op(B) is read in place, each element once per tile; the few rows of
    // op(A) are packed as B panels, and the tiles are stored transposed.
    const PackedOperand layout_at = layout(s.m, s.k, kPanelCols, stride_a, batch);
    const PackedOperand at =
        pack(ctx, layout_at, a, xa.rs, xa.cs, stride_a, scratch(ctx, 1, layout_at.size()));
    tiles(ctx, s.n, s.m, s.k, alpha, {b, false, {xb.cs, xb.rs}, stride_b}, at, beta, c, {1, s.ldc},
          stride_c, batch);
    return;
  }
  const Tensor sb = scratch(ctx, 1, packed_b_layout(s, stride_b, batch).size());
  const PackedOperand pb = pack_b(ctx, s, b, stride_b, batch, sb);
  if (s.m * s.k <= kInPlaceA) {
    tiles(ctx, s.m, s.n, s.k, alpha, {a, false, xa, stride_a}, pb, beta, c, {s.ldc, 1}, stride_c,
          batch);
    return;
  }
  const Tensor sa = scratch(ctx, 0, packed_a_layout(s, stride_a, batch).size());
  gemm_packed(ctx, s, alpha, pack_a(ctx, s, a, stride_a, batch, sa), pb, beta, c, stride_c, batch);
}

}  // namespace coamd::gemm_cpu
