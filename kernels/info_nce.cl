// Cross-entropies over logits: symmetric InfoNCE over a similarity matrix, and plain
// classification cross-entropy.
//
// Each softmax line is summarised as (top, lg): top = its largest logit, lg = log1p(the sum of
// exp(x - top) over its other entries), so lse = top + lg. Then -log p(target) =
// (top - x_target) + lg is a sum of two non-negative terms, and p(target) - 1 =
// expm1(x_target - top - lg): both stay accurate when the target is confidently right, where
// lse - x_target and p - 1 would cancel to a few correct digits in float.
//
// No FMA contraction: the positive logit must round exactly as it did when `top` was taken, or
// top - x_positive leaves the product's rounding error (~1e-7) in a loss that may be ~1e-7.
#pragma OPENCL FP_CONTRACT OFF

typedef struct {
  float top, lg;
} Line;

// Entry k of a line is x[base + k * step]; with has_exclude, an entry other than k == keep
// whose exclude value is nonzero takes no part.
Line summarise(__global const float* x, const long base, const long step, const int count,
               const float scale, __global const float* exclude, const int has_exclude,
               const int keep) {
  float top = -INFINITY;
  int arg = 0;
  for (int k = 0; k < count; ++k) {
    const long e = base + k * step;
    if (has_exclude && k != keep && exclude[e] != 0.0f) continue;
    if (x[e] * scale > top) top = x[e] * scale, arg = k;
  }
  float rest = 0.0f;
  for (int k = 0; k < count; ++k) {
    const long e = base + k * step;
    if (k == arg || (has_exclude && k != keep && exclude[e] != 0.0f)) continue;
    rest += exp(x[e] * scale - top);
  }
  Line line = {top, log1p(rest)};
  return line;
}

// Symmetric InfoNCE over sim [n, n] (rows: motions, columns: texts, positives on the diagonal),
// logits sim / temperature. Off-diagonal entries with exclude != 0 are false negatives, removed
// from both softmaxes; the diagonal is always kept.

// lines[id] = top, lines[2n + id] = lg of row id (id < n) or of column id - n (id >= n). One
// work-item per line: n is a batch size and the 2n lines are independent.
__kernel void info_nce_lines(TENSOR(lines), TENSOR(sim), TENSOR(exclude), const int has_exclude,
                             const int n, const float inv_temp) {
  BIND(lines); BIND(sim); BIND(exclude);
  const int id = get_global_id(0);
  if (id >= 2 * n) return;
  const int k = id < n ? id : id - n;
  const Line line = id < n ? summarise(sim, (long)k * n, 1, n, inv_temp, exclude, has_exclude, k)
                           : summarise(sim, k, n, n, inv_temp, exclude, has_exclude, k);
  lines[id] = line.top;
  lines[2 * n + id] = line.lg;
}

// Second stage, one work-item: loss = the mean over the 2n lines of -log p(positive).
__kernel void info_nce_finish(TENSOR(loss), TENSOR(lines), TENSOR(sim), const int n,
                              const float inv_temp) {
  BIND(loss); BIND(lines); BIND(sim);
  if (get_global_id(0) != 0) return;
  float s = 0.0f;
  for (int i = 0; i < 2 * n; ++i) {
    const int k = i < n ? i : i - n;
    s += (lines[i] - sim[(long)k * n + k] * inv_temp) + lines[2 * n + i];
  }
  loss[0] = s / (2.0f * n);
}

// d_sim[i, j] = grad_scale / (2 n temperature) * (p_row(i, j) + p_col(i, j) - 2 [i == j]), the
// probabilities being 0 on excluded entries. One work-item per row i.
__kernel void info_nce_backward(TENSOR(d_sim), TENSOR(sim), TENSOR(exclude), TENSOR(lines),
                                const int has_exclude, const int n, const float inv_temp,
                                const float grad_scale) {
  BIND(d_sim); BIND(sim); BIND(exclude); BIND(lines);
  const int i = get_global_id(0);
  if (i >= n) return;
  const float scale = grad_scale * inv_temp / (2.0f * n);
  for (int j = 0; j < n; ++j) {
    const long e = (long)i * n + j;
    const float logit = sim[e] * inv_temp;
    const float row = logit - lines[i] - lines[2 * n + i];
    const float col = logit - lines[n + j] - lines[3 * n + j];
    float g = 0.0f;
    if (i == j)
      g = expm1(row) + expm1(col);
    else if (!has_exclude || exclude[e] == 0.0f)
      g = exp(row) + exp(col);
    d_sim[e] = g * scale;
  }
}

// Plain cross-entropy over class logits [rows, classes] with int32 targets; a target outside
// [0, classes) marks an ignored row (padding).

// stats[r] = (-log p(target), 1, top, lg) for a valid row, (0, 0, top, lg) for an ignored one.
// One work-item per row.
__kernel void cross_entropy_rows(TENSOR(stats), TENSOR(logits), ITENSOR(targets), const int rows,
                                 const int classes) {
  BIND(stats); BIND(logits); BIND_INT(targets);
  const int r = get_global_id(0);
  if (r >= rows) return;
  const long base = (long)r * classes;
  const Line line = summarise(logits, base, 1, classes, 1.0f, logits, 0, 0);
  const int t = targets[r];
  const int valid = t >= 0 && t < classes;
  stats[4 * (long)r] = valid ? (line.top - logits[base + t]) + line.lg : 0.0f;
  stats[4 * (long)r + 1] = valid ? 1.0f : 0.0f;
  stats[4 * (long)r + 2] = line.top;
  stats[4 * (long)r + 3] = line.lg;
}

// loss[0] = (sum of row losses) / max(1, valid rows), from the column sums of the stats.
__kernel void cross_entropy_mean(TENSOR(loss), TENSOR(sums)) {
  BIND(loss); BIND(sums);
  if (get_global_id(0) == 0) loss[0] = sums[0] / fmax(1.0f, sums[1]);
}

// d_logits[r, c] = grad_scale (p_r(c) - [c == target_r]) / max(1, valid rows); 0 on ignored
// rows. One work-item per row.
__kernel void cross_entropy_backward(TENSOR(d_logits), TENSOR(logits), ITENSOR(targets),
                                     TENSOR(stats), TENSOR(sums), const int rows,
                                     const int classes, const float grad_scale) {
  BIND(d_logits); BIND(logits); BIND_INT(targets); BIND(stats); BIND(sums);
  const int r = get_global_id(0);
  if (r >= rows) return;
  const int t = targets[r];
  const int valid = t >= 0 && t < classes;
  const float top = stats[4 * (long)r + 2], lg = stats[4 * (long)r + 3];
  const float scale = grad_scale / fmax(1.0f, sums[1]);
  for (int c = 0; c < classes; ++c) {
    const long i = (long)r * classes + c;
    const float x = (logits[i] - top) - lg;  // top + lg first would round lg away
    d_logits[i] = valid ? scale * (c == t ? expm1(x) : exp(x)) : 0.0f;
  }
}
