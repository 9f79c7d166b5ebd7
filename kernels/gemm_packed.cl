// Register-blocked SGEMM for CPU OpenCL devices (PoCL), where local memory is plain RAM and
// barriers are expensive: each work-item keeps an 8 x 32 tile of a product T = X Y in sixteen
// float16 registers (float16 is the device's preferred width) and streams, per k, the 8 values of
// X and the 32 values of Y it needs. Either operand is read in place when its layout allows it and
// packed into panels (the kernels below) when that pays; the host picks, and splits K into blocks
// (one launch each) only when the streamed operand would not stay in cache otherwise.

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

// Writes one row of a tile: C = alpha * acc + beta * C + add over the `cols` valid columns, which
// lie `cs` apart. beta = 0 never reads C, so whatever C held before (NaN included) is ignored.
inline void gemm_store_row(__global float* crow, const int cols, const int cs, const float16 lo,
                           const float16 hi, const float alpha, const float beta,
                           const float16 add_lo, const float16 add_hi) {
  float16 x0 = fma((float16)(alpha), lo, add_lo), x1 = fma((float16)(alpha), hi, add_hi);
  if (cols == PANEL_COLS && cs == 1) {
    if (beta != 0.0f) {
      x0 += beta * vload16(0, crow);
      x1 += beta * vload16(1, crow);
    }
    vstore16(x0, 0, crow);
    vstore16(x1, 1, crow);
    return;
  }
  float v[PANEL_COLS];
  vstore16(x0, 0, v);
  vstore16(x1, 1, v);
  for (int j = 0; j < cols; ++j) {
    __global float* x = crow + (size_t)j * cs;
    *x = beta != 0.0f ? v[j] + beta * *x : v[j];
  }
}

// A tile's accumulators start at zero in the first depth block, from the work-item's saved
// partial sums (part, 16 vectors per X panel of its group) in the later ones.
#define GEMM_ROW_DECL(r)                                                  \
  float16 c##r##a = first_block ? 0.0f : part[q * 2 * PANEL_ROWS + 2 * r], \
          c##r##b = first_block ? 0.0f : part[q * 2 * PANEL_ROWS + 2 * r + 1];
#define GEMM_ROW_SAVE(r)                         \
  part[q * 2 * PANEL_ROWS + 2 * r] = c##r##a;     \
  part[q * 2 * PANEL_ROWS + 2 * r + 1] = c##r##b;
// X_AT(r) is X(row + r, p), read as a scalar so that the compiler broadcasts it straight from
// memory (a load port); one vector load of the 8 values needs a lane shuffle per row on the port
// the FMAs use, which made the tiles 20-25 % slower.
#define GEMM_ROW_FMA(r)                            \
  c##r##a = fma((float16)(X_AT(r)), y0, c##r##a); \
  c##r##b = fma((float16)(X_AT(r)), y1, c##r##b);
#define GEMM_K_LOOP(rows)                                 \
  for (int p = 0; p < bk; ++p) {                          \
    const float16 y0 = vload16(0, yp + (size_t)p * y_ps); \
    const float16 y1 = vload16(1, yp + (size_t)p * y_ps); \
    rows                                                  \
  }
#define GEMM_FMA_HALF GEMM_ROW_FMA(0) GEMM_ROW_FMA(1) GEMM_ROW_FMA(2) GEMM_ROW_FMA(3)
#define GEMM_FMA_ALL GEMM_FMA_HALF GEMM_ROW_FMA(4) GEMM_ROW_FMA(5) GEMM_ROW_FMA(6) GEMM_ROW_FMA(7)
// A panel holding at most 4 of m's rows (the last one, as at m = 49, 98, 196) does only their
// half of the FMAs; the other accumulators stay unused and are never stored.
#define GEMM_PANEL_LOOP                                   \
  if (m - row <= PANEL_ROWS / 2) {                        \
    GEMM_K_LOOP(GEMM_FMA_HALF)                            \
  } else {                                                \
    GEMM_K_LOOP(GEMM_FMA_ALL)                             \
  }
// Gathered X: row r of the tile, clamped to the last row (its results are not stored).
#define GEMM_X_ROW(r) const __global float* x##r = xp + (size_t)min(r, last) * x_rs;
#define GEMM_ROW_STORE(r)                                                                  \
  if (row + r < m)                                                                         \
    gemm_store_row(crow + (size_t)(r) * c_rs, cols, c_cs, c##r##a, c##r##b, alpha, beta,   \
                   b_lo + (bias_mode == 2 ? bias[row + r] : 0.0f),                         \
                   b_hi + (bias_mode == 2 ? bias[row + r] : 0.0f));

// Panels of X a work-item may walk (its group) and so keep partial sums of.
#define MAX_GROUP 8

// One K-block [k0, k0 + kb) of C = alpha * X Y + beta * C (+ bias) for `group` consecutive 8 x 32
// tiles (one Y panel, `group` X panels) of one batch item, X m x k and Y k x n; later K-blocks
// pass beta = 1 and no bias. Within the K-block the work-item goes over its group in depth blocks
// of depth_block, so that the Y panel's block (depth_block x 32 values) stays in L1 while each X
// panel passes it, keeping each tile's partial sums between blocks; group 1 with depth_block >= kb
// is one tile over the whole K-block. X panel iq starts at
// x + iq * x_panel and holds X(row + r, p) at [r * x_rs + p * x_cs]: packed panels, or X in place.
// x_vec says the 8 values for one p are adjacent (x_rs = 1) and all 8 may be read (zero padding,
// or rows past m that exist in the buffer); otherwise they are gathered, rows clamped to m. Y
// panel jq starts at y + jq * y_panel and holds Y(p, col + j) at [p * y_ps + j]; all 32 values
// may always be read (the host packs Y when they could not), so that columns past n only feed
// accumulators that are never stored. Consecutive work-items share one panel and
// stream the other operand's panels: with x_fast they walk X groups (work-item (X group, Y panel
// + y_panels * item)), otherwise Y panels. Element (i, j) goes to c[i * c_rs + j * c_cs]: c_cs = 1
// normally, c_rs = 1 when the host computes C^T = B^T A^T. bias_mode 1 adds bias[j] to column j,
// 2 adds bias[i] to row i, 0 adds nothing.
#define GEMM_TILE_PARAMS                                                                        \
  TENSOR(c), TENSOR(x), TENSOR(y), TENSOR(bias), const int m, const int n, const int k0,        \
      const int kb, const int c_rs, const int c_cs, const int x_panels, const int y_panels,      \
      const int items, const int x_fast, const int x_vec, const ulong x_panel, const int x_rs,  \
      const int x_cs, const ulong y_panel, const int y_ps, const ulong c_stride,                \
      const ulong x_stride, const ulong y_stride, const int bias_mode, const float alpha,       \
      const float beta
#define GEMM_TILE_ARGS                                                                          \
  c_base, c_off, x_base, x_off, y_base, y_off, bias_base, bias_off, m, n, k0, kb, c_rs, c_cs,   \
      x_panels, y_panels, items, x_fast, x_vec, x_panel, x_rs, x_cs, y_panel, y_ps, c_stride,   \
      x_stride, y_stride, bias_mode, alpha, beta
inline void gemm_tiles(GEMM_TILE_PARAMS, const int group, const int depth_block) {
  BIND(c); BIND(x); BIND(y); BIND(bias);
  const int fast = get_global_id(0);
  const int g = get_global_id(1);
  const int x_groups = (x_panels + group - 1) / group;
  const int slow_panels = x_fast ? y_panels : x_groups;
  const int item = g / slow_panels;
  const int iq0 = (x_fast ? fast : g % slow_panels) * group;
  const int jq = x_fast ? g % slow_panels : fast;
  if (item >= items || iq0 >= x_panels || jq >= y_panels) return;
  const int panels = min(group, x_panels - iq0);
  const int col = jq * PANEL_COLS;
  const int cols = min(PANEL_COLS, n - col);
  float16 b_lo = 0.0f, b_hi = 0.0f;
  if (bias_mode == 1) {
    float v[PANEL_COLS];
    for (int j = 0; j < PANEL_COLS; ++j) v[j] = j < cols ? bias[col + j] : 0.0f;
    b_lo = vload16(0, v);
    b_hi = vload16(1, v);
  }
  float16 part[2 * PANEL_ROWS * MAX_GROUP];
  for (int d0 = 0; d0 == 0 || d0 < kb; d0 += depth_block) {  // K = 0: one empty block
    const int bk = min(depth_block, kb - d0);
    const bool first_block = d0 == 0, last_block = d0 + bk >= kb;
    const __global float* yp =
        y + item * y_stride + jq * y_panel + (size_t)(k0 + d0) * y_ps;
    for (int q = 0; q < panels; ++q) {
      const int iq = iq0 + q;
      const int row = iq * PANEL_ROWS;
      const __global float* xp = x + item * x_stride + iq * x_panel + (size_t)(k0 + d0) * x_cs;
      GEMM_ROW_DECL(0) GEMM_ROW_DECL(1) GEMM_ROW_DECL(2) GEMM_ROW_DECL(3)
      GEMM_ROW_DECL(4) GEMM_ROW_DECL(5) GEMM_ROW_DECL(6) GEMM_ROW_DECL(7)
      if (x_vec) {
#define X_AT(r) xp[(size_t)p * x_cs + r]
        GEMM_PANEL_LOOP
#undef X_AT
      } else {
        const int last = min(PANEL_ROWS, m - row) - 1;
        GEMM_X_ROW(0) GEMM_X_ROW(1) GEMM_X_ROW(2) GEMM_X_ROW(3)
        GEMM_X_ROW(4) GEMM_X_ROW(5) GEMM_X_ROW(6) GEMM_X_ROW(7)
#define X_AT(r) x##r[p * x_cs]
        GEMM_PANEL_LOOP
#undef X_AT
      }
      if (!last_block) {
        GEMM_ROW_SAVE(0) GEMM_ROW_SAVE(1) GEMM_ROW_SAVE(2) GEMM_ROW_SAVE(3)
        GEMM_ROW_SAVE(4) GEMM_ROW_SAVE(5) GEMM_ROW_SAVE(6) GEMM_ROW_SAVE(7)
        continue;
      }
      __global float* crow = c + item * c_stride + (size_t)row * c_rs + (size_t)col * c_cs;
      GEMM_ROW_STORE(0) GEMM_ROW_STORE(1) GEMM_ROW_STORE(2) GEMM_ROW_STORE(3)
      GEMM_ROW_STORE(4) GEMM_ROW_STORE(5) GEMM_ROW_STORE(6) GEMM_ROW_STORE(7)
    }
  }
}

// One tile per work-item over the whole K-block: group 1 and a single depth block are constants
// here, so the compiler drops the group loop and the partial sums. group and depth_block are
// unused (both kernels take the same arguments).
__kernel void gemm_packed_tile(GEMM_TILE_PARAMS, const int group, const int depth_block) {
  gemm_tiles(GEMM_TILE_ARGS, 1, INT_MAX);
}

__kernel void gemm_packed_group(GEMM_TILE_PARAMS, const int group, const int depth_block) {
  gemm_tiles(GEMM_TILE_ARGS, group, depth_block);
}
