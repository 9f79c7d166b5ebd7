// Concatenation along the last dimension and its inverse, split: one kernel moves a rows x cols
// block between two row-major matrices at column offsets; concat runs it once per part into the
// part's columns of out, split runs it the other way. One work-item per row (rows.clh): scalar
// work-items per element were 10 % slower at 512 columns and 35-50 % slower at 66 on PoCL.
#include "rows.clh"

__kernel void concat_copy(TENSOR(dst), TENSOR(src), const int rows, const int cols,
                          const int dst_stride, const int dst_col, const int src_stride,
                          const int src_col) {
  BIND(dst); BIND(src);
  const int r = get_global_id(0);
  if (r < rows)
    row_copy(dst + (size_t)r * dst_stride + dst_col, src + (size_t)r * src_stride + src_col, cols);
}
