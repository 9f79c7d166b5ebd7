// Concatenation along the last dimension and its inverse, split: one kernel moves a rows x cols
// block between two row-major matrices at column offsets; concat runs it once per part into the
// part's columns of out, split runs it the other way. One work-item per element.

__kernel void concat_copy(TENSOR(dst), TENSOR(src), const int rows, const int cols,
                          const int dst_stride, const int dst_col, const int src_stride,
                          const int src_col) {
  BIND(dst); BIND(src);
  const int c = get_global_id(0), r = get_global_id(1);
  if (c < cols && r < rows) dst[r * dst_stride + dst_col + c] = src[r * src_stride + src_col + c];
}
