// Deterministic reductions without atomics: every work-item owns a fixed slice and sums it in a
// fixed order, and a second launch sums the partials, so equal inputs give bit-identical sums.

// out[chunk * cols + c] (= or +=) the sum of in[r * cols + c] over the rows r of the chunk.
// One work-item per (column, chunk of rows): adjacent work-items read adjacent columns.
__kernel void column_sums(TENSOR(out), TENSOR(in), const int rows, const int cols,
                          const int rows_per_chunk, const int accumulate) {
  BIND(out); BIND(in);
  const int c = get_global_id(0), chunk = get_global_id(1);
  const int begin = chunk * rows_per_chunk;
  if (c >= cols || begin >= rows) return;
  const int end = min(rows, begin + rows_per_chunk);
  float s = 0.0f;
  for (int r = begin; r < end; ++r) s += in[(long)r * cols + c];
  const long o = (long)chunk * cols + c;
  out[o] = accumulate ? out[o] + s : s;
}

// partial[i] = the sum of x[j]^2 over j = i, i + parts, i + 2 parts, ...: strided so that
// neighbouring work-items read neighbouring elements.
__kernel void sum_squares_partials(TENSOR(partial), TENSOR(x), const long n, const int parts) {
  BIND(partial); BIND(x);
  const int i = get_global_id(0);
  if (i >= parts) return;
  float s = 0.0f;
  for (long j = i; j < n; j += parts) s += x[j] * x[j];
  partial[i] = s;
}

// out[0] = sqrt(the sum of partial[0..parts)).
__kernel void sqrt_of_sum(TENSOR(out), TENSOR(partial), const int parts) {
  BIND(out); BIND(partial);
  if (get_global_id(0) != 0) return;
  float s = 0.0f;
  for (int i = 0; i < parts; ++i) s += partial[i];
  out[0] = sqrt(s);
}
