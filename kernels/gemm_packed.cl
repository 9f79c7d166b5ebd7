// Register-blocked SGEMM for CPU OpenCL devices (PoCL), where local memory is plain RAM and
// barriers are expensive: each work-item keeps an 8 x 32 tile of C in sixteen float16 registers
// (float16 is the device's preferred width) and streams packed operands that hold, per k, the 8
// values of A and the 32 values of B it needs side by side (a small A is read in place). The host
// splits K into blocks, one launch each, so a block of every panel stays in cache while all tiles
// pass over it.

#define PANEL_ROWS 8
#define PANEL_COLS 32

// Packing: a rows x depth matrix X (element (i, p) at x[i * rs + p * cs]) goes into panels of
// `width` rows: panel q holds, for each p in turn, X(q * width + r, p) for r = 0..width-1, with
// zeros past the last row. op(A) is packed with width 8, op(B) as its transpose with width 32.
// One of rs and cs is 1, and each case has its kernel so that reads are contiguous.

#define PACK_DEPTH 16
// Both packing kernels: a work-item writes PACK_DEPTH values of p of one panel q of one batch item.

// rs = 1: the width values for one p are adjacent in X and are copied as they are. Work-item
// (q + panels * item, p-chunk): neighbours read the neighbouring parts of the same cache lines.
__kernel void gemm_pack_copy(TENSOR(out), TENSOR(x), const int rows, const int depth, const int cs,
                             const int width, const int panels, const int items,
                             const ulong x_stride, const ulong out_stride) {
  BIND(out); BIND(x);
  const int g = get_global_id(0);
  const int p0 = get_global_id(1) * PACK_DEPTH;
  if (p0 >= depth || g >= panels * items) return;
  const int q = g % panels;
  const int item = g / panels;
  const int first = q * width;
  const int np = min(PACK_DEPTH, depth - p0);
  const __global float* src = x + item * x_stride + (size_t)p0 * cs + first;
  __global float* dst = out + item * out_stride + ((size_t)q * depth + p0) * width;
  const bool full = first + width <= rows;
  for (int t = 0; t < np; ++t, src += cs, dst += width) {
    if (full) {
      for (int r = 0; r < width; r += 8) vstore8(vload8(0, src + r), 0, dst + r);
    } else {
      for (int r = 0; r < width; ++r) dst[r] = first + r < rows ? src[r] : 0.0f;
    }
  }
}

// cs = 1: rows of X are contiguous; PACK_DEPTH values of each of the panel's rows are read and
// written out transposed. Work-item (p-chunk, q + panels * item).
__kernel void gemm_pack_transpose(TENSOR(out), TENSOR(x), const int rows, const int depth,
                                  const int rs, const int width, const int panels, const int items,
                                  const ulong x_stride, const ulong out_stride) {
  BIND(out); BIND(x);
  const int p0 = get_global_id(0) * PACK_DEPTH;
  const int g = get_global_id(1);
  if (p0 >= depth || g >= panels * items) return;
  const int q = g % panels;
  const int item = g / panels;
  const int first = q * width;
  const int np = min(PACK_DEPTH, depth - p0);
  float tile[PANEL_COLS * PACK_DEPTH];  // [r][p - p0]
  for (int r = 0; r < width; ++r) {
    const int i = first + r;
    const __global float* src = x + item * x_stride + (size_t)i * rs + p0;
    if (i < rows && np == PACK_DEPTH) {
      vstore16(vload16(0, src), 0, tile + r * PACK_DEPTH);
    } else {
      for (int t = 0; t < PACK_DEPTH; ++t) tile[r * PACK_DEPTH + t] = i < rows && t < np ? src[t] : 0.0f;
    }
  }
  __global float* dst = out + item * out_stride + ((size_t)q * depth + p0) * width;
  for (int t = 0; t < np; ++t)
    for (int r = 0; r < width; ++r) dst[t * width + r] = tile[r * PACK_DEPTH + t];
}

// Writes one row of a tile: C = alpha * acc + beta * C over the `cols` valid columns, which lie
// `cs` apart. beta = 0 never reads C, so whatever C held before (NaN included) is ignored.
inline void gemm_store_row(__global float* crow, const int cols, const int cs, const float16 lo,
                           const float16 hi, const float alpha, const float beta) {
  if (cols == PANEL_COLS && cs == 1) {
    float16 x0 = alpha * lo, x1 = alpha * hi;
    if (beta != 0.0f) {
      x0 += beta * vload16(0, crow);
      x1 += beta * vload16(1, crow);
    }
    vstore16(x0, 0, crow);
    vstore16(x1, 1, crow);
    return;
  }
  float v[PANEL_COLS];
  vstore16(lo, 0, v);
  vstore16(hi, 1, v);
  for (int j = 0; j < cols; ++j) {
    __global float* x = crow + (size_t)j * cs;
    *x = beta != 0.0f ? alpha * v[j] + beta * *x : alpha * v[j];
  }
}

#define GEMM_ROW_DECL(r) float16 c##r##a = 0.0f, c##r##b = 0.0f;
#define GEMM_ROW_FMA(r)                          \
  c##r##a = fma((float16)(av.s##r), b0, c##r##a); \
  c##r##b = fma((float16)(av.s##r), b1, c##r##b);
#define GEMM_K_LOOP(load_a)                                                  \
  for (int p = 0; p < kb; ++p) {                                             \
    const float8 av = load_a;                                                \
    const float16 b0 = vload16(2 * p, pb);                                   \
    const float16 b1 = vload16(2 * p + 1, pb);                               \
    GEMM_ROW_FMA(0) GEMM_ROW_FMA(1) GEMM_ROW_FMA(2) GEMM_ROW_FMA(3)          \
    GEMM_ROW_FMA(4) GEMM_ROW_FMA(5) GEMM_ROW_FMA(6) GEMM_ROW_FMA(7)          \
  }
// Unpacked A: row r of the tile, clamped to the last row of A (its results are not stored).
#define GEMM_A_ROW(r) const __global float* a##r = a_tile + (size_t)min(r, last) * a_rs;
#define GEMM_ROW_STORE(r)                                                                  \
  if (row + r < m)                                                                         \
    gemm_store_row(crow + (size_t)(r) * c_rs, cols, c_cs, c##r##a, c##r##b, alpha, beta);

// One K-block [k0, k0 + kb) of C = alpha * op(A) op(B) + beta * C for one 8 x 32 tile of one batch
// item; later blocks pass beta = 1. Consecutive work-items share one panel and stream the other
// operand's panels: with a_fast they walk A panels (work-item (A panel, B panel + b_panels *
// item)), otherwise B panels (work-item (B panel, A panel + a_panels * item)). A is either packed
// (a_packed) or read in place, op(A)(i, p) at a[i * a_rs + p * a_cs]: small items gain nothing
// from packing, whose cost then matches the product's. Element (i, j) of the product goes to
// c[i * c_rs + j * c_cs]: c_cs = 1 normally, c_rs = 1 when the host computes C^T = B^T A^T.
__kernel void gemm_packed_tile(TENSOR(c), TENSOR(a), TENSOR(bp), const int m, const int n,
                               const int k, const int k0, const int kb, const int c_rs,
                               const int c_cs,
                               const int a_panels, const int b_panels, const int items,
                               const int a_fast, const int a_packed, const int a_rs,
                               const int a_cs, const ulong c_stride, const ulong a_stride,
                               const ulong bp_stride, const float alpha, const float beta) {
  BIND(c); BIND(a); BIND(bp);
  const int fast = get_global_id(0);
  const int g = get_global_id(1);
  const int slow_panels = a_fast ? b_panels : a_panels;
  const int item = g / slow_panels;
  const int iq = a_fast ? fast : g % slow_panels;
  const int jq = a_fast ? g % slow_panels : fast;
  if (item >= items || iq >= a_panels || jq >= b_panels) return;
  const int row = iq * PANEL_ROWS;
  const __global float* pb = bp + item * bp_stride + ((size_t)jq * k + k0) * PANEL_COLS;
  GEMM_ROW_DECL(0) GEMM_ROW_DECL(1) GEMM_ROW_DECL(2) GEMM_ROW_DECL(3)
  GEMM_ROW_DECL(4) GEMM_ROW_DECL(5) GEMM_ROW_DECL(6) GEMM_ROW_DECL(7)
  if (a_packed) {
    const __global float* pa = a + item * a_stride + ((size_t)iq * k + k0) * PANEL_ROWS;
    GEMM_K_LOOP(vload8(p, pa))
  } else {
    const __global float* a_tile = a + item * a_stride + (size_t)row * a_rs + (size_t)k0 * a_cs;
    const int last = min(PANEL_ROWS, m - row) - 1;
    GEMM_A_ROW(0) GEMM_A_ROW(1) GEMM_A_ROW(2) GEMM_A_ROW(3)
    GEMM_A_ROW(4) GEMM_A_ROW(5) GEMM_A_ROW(6) GEMM_A_ROW(7)
    GEMM_K_LOOP(((float8)(a0[p * a_cs], a1[p * a_cs], a2[p * a_cs], a3[p * a_cs],
                          a4[p * a_cs], a5[p * a_cs], a6[p * a_cs], a7[p * a_cs])))
  }
  const int col = jq * PANEL_COLS;
  const int cols = min(PANEL_COLS, n - col);
  __global float* crow = c + item * c_stride + (size_t)row * c_rs + (size_t)col * c_cs;
  GEMM_ROW_STORE(0) GEMM_ROW_STORE(1) GEMM_ROW_STORE(2) GEMM_ROW_STORE(3)
  GEMM_ROW_STORE(4) GEMM_ROW_STORE(5) GEMM_ROW_STORE(6) GEMM_ROW_STORE(7)
}
