// The optimizer's passes over the flat parameter store: one work-item per element.

// AdamW (PyTorch's update, decoupled weight decay, bias correction folded into step_size and
// bc2_sqrt by the host). With clip != 0 the gradient is scaled by min(1, max_norm / (norm + 1e-6))
// as torch.nn.utils.clip_grad_norm_ does, the norm read from device memory (no host round trip);
// the stored gradients stay unscaled.
__kernel void adamw_step(TENSOR(param), TENSOR(grad), TENSOR(m), TENSOR(v), TENSOR(norm),
                         const int n, const int clip, const float max_norm, const float beta1,
                         const float beta2, const float eps, const float decay_factor,
                         const float step_size, const float bc2_sqrt) {
  BIND(param); BIND(grad); BIND(m); BIND(v); BIND(norm);
  const int i = get_global_id(0);
  if (i >= n) return;
  const float scale = clip ? fmin(1.0f, max_norm / (norm[0] + 1e-6f)) : 1.0f;
  const float g = grad[i] * scale;
  const float mi = beta1 * m[i] + (1.0f - beta1) * g;
  const float vi = beta2 * v[i] + (1.0f - beta2) * g * g;
  m[i] = mi;
  v[i] = vi;
  param[i] = param[i] * decay_factor - step_size * mi / (sqrt(vi) / bc2_sqrt + eps);
}

// ema = decay * ema + (1 - decay) * param.
__kernel void ema_update(TENSOR(ema), TENSOR(param), const int n, const float decay) {
  BIND(ema); BIND(param);
  const int i = get_global_id(0);
  if (i < n) ema[i] = decay * ema[i] + (1.0f - decay) * param[i];
}
