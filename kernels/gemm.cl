// The CLBlast path's bias epilogue (src/blas/gemm.cpp): CLBlast cannot add a bias, so C is set to
// it first and the GEMM accumulates onto it.
#include "rows.clh"

// c[r, :] = bias for the rows x cols window of C with row stride ldc; one work-item per row.
__kernel void gemm_bias_broadcast(TENSOR(c), TENSOR(bias), const int rows, const int cols,
                                  const int ldc) {
  BIND(c); BIND(bias);
  const int r = get_global_id(0);
  if (r < rows) row_copy(c + (long)r * ldc, bias, cols);
}
