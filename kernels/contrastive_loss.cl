// T2M's margin contrastive loss (ops/contrastive_loss.h). One work-item per row: B is a training
// batch (tens of rows), each row a loop over E (PoCL runs such loops at memory speed).

float squared_distance(__global const float* a, __global const float* b, const int cols) {
  float s = 0.0f;
  for (int c = 0; c < cols; ++c) {
    const float d = a[c] - b[c];
    s += d * d;
  }
  return s;
}

// partial[2 i] = ||t_i - m_i||^2, partial[2 i + 1] = max(0, margin - ||t_i - m_j||)^2, j = i + shift.
__kernel void contrastive_loss_rows(TENSOR(partial), TENSOR(text), TENSOR(motion), const int rows,
                                    const int cols, const int shift, const float margin) {
  BIND(partial); BIND(text); BIND(motion);
  const int i = get_global_id(0);
  if (i >= rows) return;
  const int j = (i + shift) % rows;
  __global const float* const t = text + (size_t)i * cols;
  partial[2 * i] = squared_distance(t, motion + (size_t)i * cols, cols);
  const float hinge = fmax(0.0f, margin - sqrt(squared_distance(t, motion + (size_t)j * cols, cols)));
  partial[2 * i + 1] = hinge * hinge;
}

// One work-item: the two means.
__kernel void contrastive_loss_finish(TENSOR(matched), TENSOR(mismatched), TENSOR(partial),
                                      const int rows) {
  BIND(matched); BIND(mismatched); BIND(partial);
  if (get_global_id(0) != 0) return;
  float pos = 0.0f, neg = 0.0f;
  for (int i = 0; i < rows; ++i) {
    pos += partial[2 * i];
    neg += partial[2 * i + 1];
  }
  matched[0] = pos / (float)rows;
  mismatched[0] = neg / (float)rows;
}

// The hinge term's factor on (t_i - m_j): d/dt_i max(0, margin - d)^2 = -2 (margin - d) / d (t_i - m_j).
float hinge_factor(__global const float* t, __global const float* m, const int cols, const float margin) {
  const float d = sqrt(squared_distance(t, m, cols));
  return d > 0.0f && d < margin ? -2.0f * (margin - d) / d : 0.0f;
}

// Work-item r writes row r of d_text (r as a text: matched with m_r, mismatched with m_{r+shift})
// and row r of d_motion (r as a motion: matched with t_r, mismatched with t_{r-shift}).
__kernel void contrastive_loss_backward(TENSOR(d_text), TENSOR(d_motion), TENSOR(text),
                                        TENSOR(motion), const int rows, const int cols,
                                        const int shift, const float margin, const float scale) {
  BIND(d_text); BIND(d_motion); BIND(text); BIND(motion);
  const int r = get_global_id(0);
  if (r >= rows) return;
  __global const float* const t = text + (size_t)r * cols;
  __global const float* const m = motion + (size_t)r * cols;
  __global const float* const m_neg = motion + (size_t)((r + shift) % rows) * cols;
  __global const float* const t_neg = text + (size_t)((r - shift + rows) % rows) * cols;
  const float as_text = hinge_factor(t, m_neg, cols, margin);
  const float as_motion = hinge_factor(t_neg, m, cols, margin);
  for (int c = 0; c < cols; ++c) {
    const float matched = 2.0f * (t[c] - m[c]);
    d_text[(size_t)r * cols + c] = scale * (matched + as_text * (t[c] - m_neg[c]));
    d_motion[(size_t)r * cols + c] = scale * (-matched - as_motion * (t_neg[c] - m[c]));
  }
}
