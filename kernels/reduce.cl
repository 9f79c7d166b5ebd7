// Deterministic reductions without atomics: every work-item owns a fixed slice and sums it in a
// fixed order, and a second launch sums the partials, so equal inputs give bit-identical sums.

// out[chunk * cols + c] (= or +=) the sum of in[r * cols + c] over the rows r of the chunk.
// One work-item per (chunk, group of 4 columns), float4 loads: neighbouring work-items read
// neighbouring columns.
__kernel void column_sums(TENSOR(out), TENSOR(in), const int rows, const int cols,
                          const int rows_per_chunk, const int accumulate) {
  BIND(out); BIND(in);
  const int quads = (cols + 3) / 4;
  const int id = get_global_id(0);
  const int chunk = id / quads, c = (id - chunk * quads) * 4;
  const int begin = chunk * rows_per_chunk;
  if (begin >= rows) return;
  const int end = min(rows, begin + rows_per_chunk);
  __global float* o = out + (long)chunk * cols + c;
  if (c + 4 <= cols) {
    float4 s = (float4)(0.0f);
    for (int r = begin; r < end; ++r) s += vload4(0, in + (long)r * cols + c);
    vstore4(accumulate ? vload4(0, o) + s : s, 0, o);
    return;
  }
  for (int k = 0; c + k < cols; ++k) {
    float s = 0.0f;
    for (int r = begin; r < end; ++r) s += in[(long)r * cols + c + k];
    o[k] = accumulate ? o[k] + s : s;
  }
}

// partial[i] = the sum of x[j]^2 over the contiguous slice [i * per_item, (i + 1) * per_item)
// (per_item a multiple of 4), float4 loads.
__kernel void sum_squares_partials(TENSOR(partial), TENSOR(x), const long n, const int parts,
                                   const long per_item) {
  BIND(partial); BIND(x);
  const int i = get_global_id(0);
  if (i >= parts) return;
  const long begin = i * per_item, end = min(n, begin + per_item);
  float4 s4 = (float4)(0.0f);
  long j = begin;
  for (; j + 4 <= end; j += 4) {
    const float4 v = vload4(0, x + j);
    s4 += v * v;
  }
  float s = (s4.x + s4.y) + (s4.z + s4.w);
  for (; j < end; ++j) s += x[j] * x[j];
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
