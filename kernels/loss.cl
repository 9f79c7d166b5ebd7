// Masked regression losses: sum_r mask_r sum_c f(pred - target) / (C max(1, sum_r mask_r)).
// kind: 0 = L1, 1 = SmoothL1 (PyTorch's, with beta), 2 = MSE. Rows whose mask is 0 are padding
// and never read, so garbage in padded rows cannot leak into the loss or the gradient.
#include "block16.clh"

// The per-element loss on 16 differences at once: the forward's scalar loop over a row ran at
// half of STREAM on PoCL. A zero difference, as in the zero-padded end of a row (block16.clh),
// has loss 0.
float16 regression_value(const int kind, const float16 d, const float beta) {
  const float16 a = fabs(d);
  if (kind == 0) return a;
  if (kind == 1) return select(a - 0.5f * beta, 0.5f * d * d / beta, a < beta);
  return d * d;
}

// The backward stays scalar: PoCL runs its per-row loop at STREAM speed, faster than float16
// blocks with a ragged end (66 columns).
float regression_slope(const int kind, const float d, const float beta) {
  if (kind == 1 && fabs(d) < beta) return d / beta;
  if (kind == 2) return 2.0f * d;
  return sign(d);
}

float row_weight(__global const float* mask, const int has_mask, const int r) {
  return has_mask ? mask[r] : 1.0f;
}

// First stage: work-item j sums the rows [j * rows_per_item, ...) into partial[2j] (weighted loss)
// and partial[2j + 1] (the mask total).
__kernel void regression_loss_partials(TENSOR(partial), TENSOR(pred), TENSOR(target), TENSOR(mask),
                                       const int has_mask, const int rows, const int cols,
                                       const int rows_per_item, const int kind, const float beta) {
  BIND(partial); BIND(pred); BIND(target); BIND(mask);
  const int j = get_global_id(0);
  const int begin = j * rows_per_item;
  if (begin >= rows) return;
  const int end = min(rows, begin + rows_per_item);
  float total = 0.0f, weight = 0.0f;
  for (int r = begin; r < end; ++r) {
    const float m = row_weight(mask, has_mask, r);
    weight += m;
    if (m == 0.0f) continue;
    __global const float* const p = pred + (size_t)r * cols;
    __global const float* const q = target + (size_t)r * cols;
    float16 s = 0.0f;
    for (int c = 0; c < cols; c += 16) {
      const int w = min(16, cols - c);
      s += regression_value(kind, load16(p + c, w) - load16(q + c, w), beta);
    }
    total += m * hsum16(s);
  }
  partial[2 * j] = total;
  partial[2 * j + 1] = weight;
}

// Second stage, one work-item: loss[0] from the `parts` pairs of partial sums.
__kernel void regression_loss_finish(TENSOR(loss), TENSOR(partial), const int parts,
                                     const int cols) {
  BIND(loss); BIND(partial);
  if (get_global_id(0) != 0) return;
  float total = 0.0f, weight = 0.0f;
  for (int j = 0; j < parts; ++j) {
    total += partial[2 * j];
    weight += partial[2 * j + 1];
  }
  loss[0] = total / ((float)cols * fmax(1.0f, weight));
}

// d_pred = grad_scale mask_r f'(pred - target) / (C max(1, total)), total = mask_total[0] with a
// mask, else rows. One work-item per row.
__kernel void regression_loss_backward(TENSOR(d_pred), TENSOR(pred), TENSOR(target), TENSOR(mask),
                                       TENSOR(mask_total), const int has_mask, const int rows,
                                       const int cols, const int kind, const float beta,
                                       const float grad_scale) {
  BIND(d_pred); BIND(pred); BIND(target); BIND(mask); BIND(mask_total);
  const int r = get_global_id(0);
  if (r >= rows) return;
  const float m = row_weight(mask, has_mask, r);
  const float total = has_mask ? mask_total[0] : (float)rows;
  const float scale = grad_scale * m / ((float)cols * fmax(1.0f, total));
  for (long i = (long)r * cols; i < (long)(r + 1) * cols; ++i)
    d_pred[i] = m == 0.0f ? 0.0f : scale * regression_slope(kind, pred[i] - target[i], beta);
}
