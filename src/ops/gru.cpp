#include "ops/gru.h"

#include <string>

#include "blas/gemm.h"
#include "ops/check.h"
#include "ops/linear.h"

namespace coamd::ops {
namespace {

// GRU_REVERSE, GRU_D_OUT in kernels/gru.cl
constexpr int kReverse = 1, kDOut = 2;

struct Dims {
  int B, T, I, H;
  size_t frames() const { return size_t(B) * T; }
  // One work-item per (sample, block of 16 hidden units), as kernels/gru.cl.
  Range blocks() const { return Range::linear(size_t(B) * ((H + 15) / 16)); }
};

void require_params(const char* op, const Dims& d, const GruParams& p, bool gradients) {
  const char* what = gradients ? "gradients" : "parameters";
  for (const Tensor* w : {&p.weight_ih, &p.weight_hh})
    require(gradients || !w->empty(), std::string(op) + ": the " + what + " need both weights");
  if (!p.weight_ih.empty()) require_shape(p.weight_ih, {3 * d.H, d.I}, op);
  if (!p.weight_hh.empty()) require_shape(p.weight_hh, {3 * d.H, d.H}, op);
  if (!p.bias_ih.empty()) require_shape(p.bias_ih, {3 * d.H}, op);
  if (!p.bias_hh.empty()) require_shape(p.bias_hh, {3 * d.H}, op);
}

// The shape and the tensors both passes share.
Dims check(const char* op, const GruShape& s, const Tensor& workspace, const Tensor& in,
           const Tensor& lengths, const Tensor& h0, const Tensor& out, const Tensor& gates,
           const GruParams& params) {
  require(s.batch > 0 && s.length > 0 && s.input > 0 && s.hidden > 0,
          std::string(op) + ": batch, length, input and hidden must be positive, got " +
              std::to_string(s.batch) + ", " + std::to_string(s.length) + ", " +
              std::to_string(s.input) + ", " + std::to_string(s.hidden));
  const Dims d{s.batch, s.length, s.input, s.hidden};
  checked_int(op, int64_t(d.frames()) * 7 * d.H + int64_t(d.B) * d.H);
  checked_int(op, int64_t(d.frames()) * d.I);
  require_shape(in, {d.B, d.T, d.I}, op);
  require(lengths.dtype == DType::i32,
          std::string(op) + ": lengths '" + lengths.name + "' must be int32");
  require_shape(lengths, {d.B}, op);
  require_shape(h0, {d.B, d.H}, op);
  require_shape(out, {d.B, d.T, d.H}, op);
  require_shape(gates, {d.B, d.T, 4 * d.H}, op);
  require(workspace.numel() >= int64_t(gru_workspace_size(s)),
          std::string(op) + ": workspace '" + workspace.name + "' " +
              shape_string(workspace.shape) + " needs " + std::to_string(gru_workspace_size(s)) +
              " floats");
  require_params(op, d, params, false);
  return d;
}

}  // namespace

size_t gru_workspace_size(const GruShape& s) {
  return size_t(s.batch) * s.length * 7 * s.hidden + size_t(s.batch) * s.hidden;
}

void gru_forward(Context& ctx, const GruShape& shape, const Tensor& out, const Tensor& final,
                 const Tensor& gates, const Tensor& workspace, const Tensor& in,
                 const Tensor& lengths, const Tensor& h0, const GruParams& p) {
  const char* op = "gru_forward";
  const Dims d = check(op, shape, workspace, in, lengths, h0, out, gates, p);
  require_shape(final, {d.B, d.H}, op);
  const Tensor gx = workspace.view(0, {int64_t(d.frames()), 3 * d.H}, "gru input projection");
  const Tensor gh = workspace.view(d.frames() * 3 * d.H, {d.B, 3 * d.H}, "gru recurrent projection");
  linear_forward(ctx, gx, in.reshaped({int64_t(d.frames()), d.I}), p.weight_ih, p.bias_ih);
  copy(ctx, final, h0);  // `final` is the running state
  const int flags = shape.reverse ? kReverse : 0;
  for (int s = 0; s < d.T; ++s) {
    linear_forward(ctx, gh, final, p.weight_hh, p.bias_hh);
    ctx.launch("gru", "gru_forward_step", d.blocks(), out, final, gates, gx, gh, lengths, d.B,
               d.T, d.H, s, flags);
  }
}

void gru_backward(Context& ctx, const GruShape& shape, const Tensor& d_in, const Tensor& d_h0,
                  const GruParams& d_params, const Tensor& workspace, const Tensor& d_out,
                  const Tensor& d_final, const Tensor& in, const Tensor& lengths, const Tensor& h0,
                  const Tensor& out, const Tensor& gates, const GruParams& p) {
  const char* op = "gru_backward";
  const Dims d = check(op, shape, workspace, in, lengths, h0, out, gates, p);
  require_params(op, d, d_params, true);
  if (!d_in.empty()) require_shape(d_in, in.shape, op);
  if (!d_h0.empty()) require_shape(d_h0, h0.shape, op);
  if (!d_out.empty()) require_shape(d_out, out.shape, op);
  if (!d_final.empty()) require_shape(d_final, {d.B, d.H}, op);
  const size_t gate_grads = d.frames() * 3 * d.H;
  const Tensor d_gx = workspace.view(0, {int64_t(d.frames()), 3 * d.H}, "gru d_gx");
  const Tensor d_gh = workspace.view(gate_grads, {int64_t(d.frames()), 3 * d.H}, "gru d_gh");
  const Tensor h_prev = workspace.view(2 * gate_grads, {int64_t(d.frames()), d.H}, "gru h_prev");
  // The running gradient of the state; it ends as d_h0.
  const Tensor dh = d_h0.empty() ? workspace.view(7 * d.frames() * d.H, {d.B, d.H}, "gru dh") : d_h0;
  if (d_final.empty())
    fill(ctx, dh, 0.0f);
  else
    copy(ctx, dh, d_final);
  const int flags = (shape.reverse ? kReverse : 0) | (d_out.empty() ? 0 : kDOut);
  const GemmShape through_w_hh = dense_gemm(Trans::no, Trans::no, d.B, d.H, 3 * d.H);
  for (int s = d.T - 1; s >= 0; --s) {
    ctx.launch("gru", "gru_backward_step", d.blocks(), dh, d_gx, d_gh, h_prev,
               d_out.empty() ? out : d_out, gates, out, h0, lengths, d.B, d.T, d.H, s, flags);
    gemm(ctx, through_w_hh, 1.0f, d_gh.view(size_t(s) * d.B * 3 * d.H, {d.B, 3 * d.H}, "gru d_gh step"),
         p.weight_hh, 1.0f, dh);
  }
  linear_backward(ctx, d_in.empty() ? Tensor() : d_in.reshaped({int64_t(d.frames()), d.I}),
                  d_params.weight_ih, d_params.bias_ih, d_gx,
                  in.reshaped({int64_t(d.frames()), d.I}), p.weight_ih);
  linear_backward(ctx, Tensor(), d_params.weight_hh, d_params.bias_hh, d_gh, h_prev, p.weight_hh);
}

}  // namespace coamd::ops
