// Linear layers are GEMMs (src/blas); this file holds the bias broadcast that the forward GEMM
// accumulates onto. The bias gradient is a column reduction in reduce.cl.

// out[r, c] = bias[c]; one work-item per element.
__kernel void linear_bias_broadcast(TENSOR(out), TENSOR(bias), const int rows, const int cols) {
  BIND(out); BIND(bias);
  const int c = get_global_id(0), r = get_global_id(1);
  if (c < cols && r < rows) out[(long)r * cols + c] = bias[c];
}
