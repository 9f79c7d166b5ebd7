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
