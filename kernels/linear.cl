// Linear layers are GEMMs (src/blas); this file holds the bias broadcast that the forward GEMM
// accumulates onto. The bias gradient is a column reduction in reduce.cl.
#include "rows.clh"

// out[r, :] = bias; one work-item per row.
__kernel void linear_bias_broadcast(TENSOR(out), TENSOR(bias), const int rows, const int cols) {
  BIND(out); BIND(bias);
  const int r = get_global_id(0);
  if (r < rows) row_copy(out + (long)r * cols, bias, cols);
}
