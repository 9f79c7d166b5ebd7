// The per-step gate kernels of ops/gru.h. One work-item per (sample, block of 16 hidden units):
// step s of sample b works on its frame t = s (forwards) or L_b - 1 - s (reverse) while s < L_b;
// for s >= L_b it writes the zeros of padded frame s instead, so the T steps together write every
// frame of out, gates and the backward's buffers exactly once and nothing stale is left behind.
#include "block16.clh"

#define GRU_REVERSE 1
#define GRU_D_OUT 2  // the backward has a gradient of the outputs

inline float16 sigmoid16(const float16 x) { return 1.0f / (1.0f + exp(-x)); }

// gx [B, T, 3H]: x W_ih^T + b_ih of every frame; gh [B, 3H]: h W_hh^T + b_hh of this step's state
// h [B, H], which is updated in place. gates [B, T, 4H]: r, z, n, W_hn h + b_hn.
__kernel void gru_forward_step(TENSOR(out), TENSOR(h), TENSOR(gates), TENSOR(gx), TENSOR(gh),
                               ITENSOR(lengths), const int B, const int T, const int H,
                               const int s, const int flags) {
  BIND(out); BIND(h); BIND(gates); BIND(gx); BIND(gh); BIND_INT(lengths);
  int b, c, w;
  if (!block16_of_group(B, H, &b, &c, &w)) return;
  const int L = clamp(lengths[b], 0, T);
  if (s >= L) {
    const size_t pad = (size_t)b * T + s;
    store16((float16)0.0f, out + pad * H + c, w);
    for (int k = 0; k < 4; ++k) store16((float16)0.0f, gates + pad * 4 * H + k * H + c, w);
    return;
  }
  const size_t f = (size_t)b * T + ((flags & GRU_REVERSE) ? L - 1 - s : s);
  __global const float* x = gx + f * 3 * H + c;
  __global const float* r_h = gh + (size_t)b * 3 * H + c;
  const float16 r = sigmoid16(load16(x, w) + load16(r_h, w));
  const float16 z = sigmoid16(load16(x + H, w) + load16(r_h + H, w));
  const float16 hn = load16(r_h + 2 * H, w);
  const float16 n = tanh(load16(x + 2 * H, w) + r * hn);
  __global float* state = h + (size_t)b * H + c;
  const float16 next = (1.0f - z) * n + z * load16(state, w);
  store16(next, state, w);
  store16(next, out + f * H + c, w);
  __global float* g = gates + f * 4 * H + c;
  store16(r, g, w);
  store16(z, g + H, w);
  store16(n, g + 2 * H, w);
  store16(hn, g + 3 * H, w);
}

// dh [B, H]: the gradient of the state after this step, replaced by the gradient of the state
// before it through z (the host adds the part through W_hh with a GEMM). Writes the gradients of
// the gate pre-activations: d_gx [B, T, 3H] at the frame (input side: dr, dz, dn) and row s * B + b
// of d_gh [T * B, 3H] (recurrent side: dr, dz, r * dn), and the state before the step as row
// s * B + b of h_prev [T * B, H], so the recurrent weight gradients of all steps are one GEMM.
__kernel void gru_backward_step(TENSOR(dh), TENSOR(d_gx), TENSOR(d_gh), TENSOR(h_prev),
                                TENSOR(d_out), TENSOR(gates), TENSOR(out), TENSOR(h0),
                                ITENSOR(lengths), const int B, const int T, const int H,
                                const int s, const int flags) {
  BIND(dh); BIND(d_gx); BIND(d_gh); BIND(h_prev); BIND(d_out); BIND(gates); BIND(out); BIND(h0);
  BIND_INT(lengths);
  int b, c, w;
  if (!block16_of_group(B, H, &b, &c, &w)) return;
  const int L = clamp(lengths[b], 0, T);
  const size_t row = (size_t)s * B + b;
  __global float* dgh = d_gh + row * 3 * H + c;
  if (s >= L) {
    __global float* dgx = d_gx + ((size_t)b * T + s) * 3 * H + c;
    for (int k = 0; k < 3; ++k) {
      store16((float16)0.0f, dgx + k * H, w);
      store16((float16)0.0f, dgh + k * H, w);
    }
    store16((float16)0.0f, h_prev + row * H + c, w);
    return;
  }
  const bool reverse = flags & GRU_REVERSE;
  const int t = reverse ? L - 1 - s : s;
  const size_t f = (size_t)b * T + t;
  const float16 prev = s == 0 ? load16(h0 + (size_t)b * H + c, w)
                              : load16(out + ((size_t)b * T + (reverse ? t + 1 : t - 1)) * H + c, w);
  __global float* state = dh + (size_t)b * H + c;
  float16 g = load16(state, w);
  if (flags & GRU_D_OUT) g += load16(d_out + f * H + c, w);
  __global const float* gt = gates + f * 4 * H + c;
  const float16 r = load16(gt, w), z = load16(gt + H, w), n = load16(gt + 2 * H, w);
  const float16 hn = load16(gt + 3 * H, w);
  const float16 dn = g * (1.0f - z) * (1.0f - n * n);
  const float16 dr = dn * hn * r * (1.0f - r);
  const float16 dz = g * (prev - n) * z * (1.0f - z);
  __global float* dgx = d_gx + f * 3 * H + c;
  store16(dr, dgx, w);
  store16(dz, dgx + H, w);
  store16(dn, dgx + 2 * H, w);
  store16(dr, dgh, w);
  store16(dz, dgh + H, w);
  store16(dn * r, dgh + 2 * H, w);
  store16(prev, h_prev + row * H + c, w);
  store16(g * z, state, w);
}
