// Embedding lookup (gather) and its gradient (scatter-add, without atomics).

// One work-item per output element. An id outside the table (the launcher rejects those) yields
// zeros instead of a read outside the table.
__kernel void embedding_forward(TENSOR(out), TENSOR(table), ITENSOR(ids), const int n,
                                const int vocab, const int dim) {
  BIND(out); BIND(table); BIND_INT(ids);
  const int d = get_global_id(0), row = get_global_id(1);
  if (d >= dim || row >= n) return;
  const int id = ids[row];
  out[row * dim + d] = id >= 0 && id < vocab ? table[id * dim + d] : 0.0f;
}

// One work-item owns EMBEDDING_CHUNK features of one table row and scans every id in order, so
// each element of d_table has a single writer and a fixed summation order: deterministic
// without atomics. Ids outside the table match no row.
#define EMBEDDING_CHUNK 32
__kernel void embedding_backward(TENSOR(d_table), TENSOR(d_out), ITENSOR(ids), const int n,
                                 const int vocab, const int dim) {
  BIND(d_table); BIND(d_out); BIND_INT(ids);
  const int first = get_global_id(0) * EMBEDDING_CHUNK, v = get_global_id(1);
  if (first >= dim || v >= vocab) return;
  const int last = min(first + EMBEDDING_CHUNK, dim);
  __global float* const grad = d_table + v * dim;
  for (int k = 0; k < n; ++k) {
    if (ids[k] != v) continue;
    for (int d = first; d < last; ++d) grad[d] += d_out[k * dim + d];
  }
}
