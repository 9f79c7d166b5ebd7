// Symmetric InfoNCE over a similarity matrix sim [n, n] (rows: motions, columns: texts, positives
// on the diagonal), logits sim / temperature. Off-diagonal entries with exclude != 0 are false
// negatives, removed from both softmaxes; the diagonal is always kept.

bool kept(__global const float* exclude, const int has_exclude, const long e, const int k,
          const int line) {
  return k == line || !has_exclude || exclude[e] == 0.0f;
}

// lse[id]: logsumexp of the kept logits of row id (id < n) or of column id - n (id >= n).
// One work-item per line: n is a batch size, and the 2n lines are independent.
__kernel void info_nce_logsumexp(TENSOR(lse), TENSOR(sim), TENSOR(exclude), const int has_exclude,
                                 const int n, const float inv_temp) {
  BIND(lse); BIND(sim); BIND(exclude);
  const int id = get_global_id(0);
  if (id >= 2 * n) return;
  const int line = id < n ? id : id - n;
  const long base = id < n ? (long)line * n : line;
  const long step = id < n ? 1 : n;
  float top = -INFINITY;
  for (int k = 0; k < n; ++k) {
    const long e = base + k * step;
    if (kept(exclude, has_exclude, e, k, line)) top = fmax(top, sim[e] * inv_temp);
  }
  float s = 0.0f;
  for (int k = 0; k < n; ++k) {
    const long e = base + k * step;
    if (kept(exclude, has_exclude, e, k, line)) s += exp(sim[e] * inv_temp - top);
  }
  lse[id] = top + log(s);
}

// Second stage, one work-item: loss = (sum over the 2n lines of lse - positive logit) / (2n).
__kernel void info_nce_finish(TENSOR(loss), TENSOR(lse), TENSOR(sim), const int n,
                              const float inv_temp) {
  BIND(loss); BIND(lse); BIND(sim);
  if (get_global_id(0) != 0) return;
  float s = 0.0f;
  for (int i = 0; i < n; ++i) {
    const float positive = sim[(long)i * n + i] * inv_temp;
    s += (lse[i] - positive) + (lse[n + i] - positive);
  }
  loss[0] = s / (2.0f * n);
}

// d_sim[i, j] = grad_scale / (2 n temperature) * (p_row(i, j) + p_col(i, j) - 2 [i == j]), the
// softmax probabilities being 0 on excluded entries. One work-item per element.
__kernel void info_nce_backward(TENSOR(d_sim), TENSOR(sim), TENSOR(exclude), TENSOR(lse),
                                const int has_exclude, const int n, const float inv_temp,
                                const float grad_scale) {
  BIND(d_sim); BIND(sim); BIND(exclude); BIND(lse);
  const int j = get_global_id(0), i = get_global_id(1);
  if (i >= n || j >= n) return;
  const long e = (long)i * n + j;
  float g = i == j ? -2.0f : 0.0f;
  if (kept(exclude, has_exclude, e, j, i)) {
    const float logit = sim[e] * inv_temp;
    g += exp(logit - lse[i]) + exp(logit - lse[n + j]);
  }
  d_sim[e] = g * grad_scale * inv_temp / (2.0f * n);
}

// Plain cross-entropy over class logits [rows, classes] with int32 targets; a target outside
// [0, classes) marks an ignored row (padding).

// stats[r] = (lse_r - logit_r,target, 1, lse_r) for a valid row, (0, 0, lse_r) for an ignored
// one. One work-item per row.
__kernel void cross_entropy_rows(TENSOR(stats), TENSOR(logits), ITENSOR(targets), const int rows,
                                 const int classes) {
  BIND(stats); BIND(logits); BIND_INT(targets);
  const int r = get_global_id(0);
  if (r >= rows) return;
  __global const float* row = logits + (long)r * classes;
  float top = -INFINITY;
  for (int c = 0; c < classes; ++c) top = fmax(top, row[c]);
  float s = 0.0f;
  for (int c = 0; c < classes; ++c) s += exp(row[c] - top);
  const float lse = top + log(s);
  const int t = targets[r];
  const int valid = t >= 0 && t < classes;
  stats[3 * (long)r] = valid ? lse - row[t] : 0.0f;
  stats[3 * (long)r + 1] = valid ? 1.0f : 0.0f;
  stats[3 * (long)r + 2] = lse;
}

// loss[0] = (sum of row losses) / max(1, valid rows), from the column sums of the stats.
__kernel void cross_entropy_mean(TENSOR(loss), TENSOR(sums)) {
  BIND(loss); BIND(sums);
  if (get_global_id(0) == 0) loss[0] = sums[0] / fmax(1.0f, sums[1]);
}

// d_logits[r, c] = grad_scale (softmax_r(c) - [c == target_r]) / max(1, valid rows); 0 on
// ignored rows. One work-item per element.
__kernel void cross_entropy_backward(TENSOR(d_logits), TENSOR(logits), ITENSOR(targets),
                                     TENSOR(stats), TENSOR(sums), const int rows,
                                     const int classes, const float grad_scale) {
  BIND(d_logits); BIND(logits); BIND_INT(targets); BIND(stats); BIND(sums);
  const int c = get_global_id(0), r = get_global_id(1);
  if (c >= classes || r >= rows) return;
  const long i = (long)r * classes + c;
  const int t = targets[r];
  if (t < 0 || t >= classes) {
    d_logits[i] = 0.0f;
    return;
  }
  const float p = exp(logits[i] - stats[3 * (long)r + 2]);
  d_logits[i] = grad_scale * (p - (c == t ? 1.0f : 0.0f)) / fmax(1.0f, sums[1]);
}
