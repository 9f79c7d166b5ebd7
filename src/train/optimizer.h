// AdamW over a ParamStore's flat buffers (one fused pass per step), global gradient-norm
// clipping computed on the device, and the parameter EMA. Nothing here reads back to the host.
#pragma once

#include <cstdint>

#include "runtime/context.h"
#include "runtime/tensor.h"

namespace coamd::train {

struct AdamWConfig {
  float beta1 = 0.9f, beta2 = 0.99f, eps = 1e-8f, weight_decay = 0.0f;
  float max_grad_norm = 0.0f;  // 0 = no clipping
};

// out_norm[0] = the L2 norm of all gradients of `store` (its padding is zero), two-stage and
// deterministic.
void grad_norm(Context& ctx, const ParamStore& store, const Tensor& out_norm);

class AdamW {
 public:
  // m and v start at zero; `store` must be allocated and outlive the optimizer.
  AdamW(Context& ctx, ParamStore& store, AdamWConfig config);

  // One update of every parameter with learning rate lr (PyTorch's AdamW: p *= 1 - lr wd, then
  // p -= lr / (1 - beta1^t) * m / (sqrt(v / (1 - beta2^t)) + eps)), after clipping the
  // gradients to max_grad_norm when that is set. The gradients themselves are not modified.
  void step(Context& ctx, float lr);

  int64_t steps() const { return steps_; }
  // The moment buffers, laid out like the store's flat buffers (checkpoints write and read them).
  Tensor m() const { return m_; }
  Tensor v() const { return v_; }
  // For resuming: the number of steps already taken (m and v are restored through m() / v()).
  void set_state(int64_t steps);

  const AdamWConfig& config() const { return config_; }
  // One element on the device: the gradient norm of the last step, computed only when clipping.
  Tensor last_grad_norm() const { return norm_; }

 private:
  ParamStore& store_;
  AdamWConfig config_;
  Tensor m_, v_, norm_, scratch_;
  int64_t steps_ = 0;
};

// ema = decay * ema + (1 - decay) * params, over flat tensors of equal size.
void ema_update(Context& ctx, const Tensor& ema, const Tensor& params, float decay);

}  // namespace coamd::train
