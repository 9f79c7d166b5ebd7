// Embedding lookup (gather) and its gradient (scatter-add, without atomics).
#include "rows.clh"

// One work-item per output row (rows.clh). An id outside the table (the launcher rejects those)
// yields zeros instead of a read outside the table.
__kernel void embedding_forward(TENSOR(out), TENSOR(table), ITENSOR(ids), const int n,
                                const int vocab, const int dim) {
  BIND(out); BIND(table); BIND_INT(ids);
  const int row = get_global_id(0);
  if (row >= n) return;
  const int id = ids[row];
  __global float* const dst = out + (size_t)row * dim;
  if (id >= 0 && id < vocab)
    row_copy(dst, table + (size_t)id * dim, dim);
  else
    row_fill(dst, 0.0f, dim);
}

// One work-item owns one table row and scans every id in order, so each element of d_table has a
// single writer and a fixed summation order: deterministic without atomics. Ids are compared 16
// at a time (one vector compare skips a block without a match); each match adds its d_out row.
// Ids outside the table match no row.
__kernel void embedding_backward(TENSOR(d_table), TENSOR(d_out), ITENSOR(ids), const int n,
                                 const int vocab, const int dim) {
  BIND(d_table); BIND(d_out); BIND_INT(ids);
  const int v = get_global_id(0);
  if (v >= vocab) return;
  __global float* const grad = d_table + (size_t)v * dim;
  for (int k0 = 0; k0 < n; k0 += 16) {
    if (k0 + 16 <= n && !any(vload16(0, ids + k0) == v)) continue;
    for (int k = k0; k < min(n, k0 + 16); ++k)
      if (ids[k] == v) row_add(grad, d_out + (size_t)k * dim, dim);
  }
}
