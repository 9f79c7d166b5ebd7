// Deterministic reductions without atomics: every work-item owns a fixed slice and sums it in a
// fixed order, and a second launch sums the partials, so equal inputs give bit-identical sums.

// out[chunk * cols + c] (= or +=) the sum of in[r * cols + c] over the rows r of the chunk.
// One work-item per (chunk, block of 16 columns), float16 loads (1.7x faster than float4 ones at
// 64 and 512 columns on PoCL): neighbouring work-items read neighbouring columns. A ragged last
// block sums its columns one by one (the same order).
__kernel void column_sums(TENSOR(out), TENSOR(in), const int rows, const int cols,
                          const int rows_per_chunk, const int accumulate) {
  BIND(out); BIND(in);
  const int blocks = (cols + 15) / 16;
  const int id = get_global_id(0);
  const int chunk = id / blocks, c = (id - chunk * blocks) * 16;
  const int begin = chunk * rows_per_chunk;
  if (begin >= rows) return;
  const int end = min(rows, begin + rows_per_chunk);
  __global float* o = out + (long)chunk * cols + c;
  if (c + 16 <= cols) {
    float16 s = 0.0f;
    for (int r = begin; r < end; ++r) s += vload16(0, in + (long)r * cols + c);
    vstore16(accumulate ? vload16(0, o) + s : s, 0, o);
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

// out[0] = sqrt(the sum of partial[0..parts)). Sixteen interleaved running sums keep each
// rounding chain at parts / 16 additions (a single running sum over 4096 partials lost ~1e-6).
__kernel void sqrt_of_sum(TENSOR(out), TENSOR(partial), const int parts) {
  BIND(out); BIND(partial);
  if (get_global_id(0) != 0) return;
  float16 s16 = (float16)(0.0f);
  int i = 0;
  for (; i + 16 <= parts; i += 16) s16 += vload16(0, partial + i);
  const float8 s8 = s16.lo + s16.hi;
  const float4 s4 = s8.lo + s8.hi;
  float s = (s4.x + s4.y) + (s4.z + s4.w);
  for (; i < parts; ++i) s += partial[i];
  out[0] = sqrt(s);
}
