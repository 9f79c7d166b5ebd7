#include "ops/conv1d.h"

#include <algorithm>
#include <string>

#include "blas/gemm.h"
#include "ops/check.h"
#include "ops/linear.h"

namespace coamd::ops {
namespace {

// A 1x1 convolution without stride or padding is a linear layer on the input as it is.
bool is_pointwise(const Conv1dShape& s) { return s.kernel == 1 && s.stride == 1 && s.padding == 0; }

std::string describe(const Conv1dShape& s) {
  return "B=" + std::to_string(s.batch) + " T_in=" + std::to_string(s.length_in) +
         " C_in=" + std::to_string(s.channels_in) + " C_out=" + std::to_string(s.channels_out) +
         " K=" + std::to_string(s.kernel) + " stride=" + std::to_string(s.stride) +
         " padding=" + std::to_string(s.padding) + " dilation=" + std::to_string(s.dilation);
}

void check_conv(const char* op, const Conv1dShape& s, const Tensor& out, const Tensor& in,
                const Tensor& weight, const Tensor& bias, const Tensor& workspace) {
  require(s.batch >= 1 && s.length_in >= 1 && s.channels_in >= 1 && s.channels_out >= 1 &&
              s.kernel >= 1 && s.stride >= 1 && s.padding >= 0 && s.dilation >= 1,
          std::string(op) + ": invalid shape " + describe(s));
  require(s.length_out() >= 1,
          std::string(op) + ": the kernel does not fit the padded input: " + describe(s));
  require_shape(in, {s.batch, s.length_in, s.channels_in}, op);
  require_shape(out, {s.batch, s.length_out(), s.channels_out}, op);
  require_shape(weight, {s.channels_out, s.kernel, s.channels_in}, op);
  if (!bias.empty()) require_shape(bias, {s.channels_out}, op);
  const size_t need = conv1d_workspace_size(s);
  if (need > 0)
    require(!workspace.empty() && static_cast<size_t>(workspace.numel()) >= need,
            std::string(op) + ": workspace '" + workspace.name + "' " +
                shape_string(workspace.shape) + " is smaller than the " + std::to_string(need) +
                " elements needed for " + describe(s));
  checked_int(op, static_cast<int64_t>(need));
}

Tensor columns(const Conv1dShape& s, const Tensor& workspace) {
  return workspace.view(0, {int64_t{s.batch} * s.length_out(), int64_t{s.kernel} * s.channels_in},
                        "conv1d columns");
}

void launch_lowering(Context& ctx, const char* kernel, const Conv1dShape& s, const Tensor& dst,
                     const Tensor& src, size_t work_items) {
  ctx.launch("conv1d", kernel, Range::linear(work_items), dst, src, s.batch, s.length_in,
             s.channels_in, s.length_out(), s.kernel, s.stride, s.padding, s.dilation);
}

// One work-item per (column row, tap).
void im2col(Context& ctx, const Conv1dShape& s, const Tensor& col, const Tensor& in) {
  launch_lowering(ctx, "conv1d_im2col", s, col, in, size_t(s.batch) * s.length_out() * s.kernel);
}

Tensor as_matrix(const Tensor& t) { return t.reshaped({t.dim(0), t.numel() / t.dim(0)}); }

// A stride-1 convolution that keeps the length and has a tap reading the same frame (padding =
// centre * dilation): output rows are sums over taps of input rows shifted by k * dilation -
// padding, so the forward needs no im2col.
bool has_centre_tap(const Conv1dShape& s) {
  return s.stride == 1 && s.length_out() == s.length_in && s.padding % s.dilation == 0 &&
         s.padding / s.dilation < s.kernel;
}

// The tensor from element `offset` on (an operand of a strided-batched GEMM).
Tensor from(const Tensor& t, int64_t offset, const char* name) {
  return t.view(size_t(offset), {t.numel() - offset}, name);
}

// The tap GEMMs of a convolution with a centre tap, shift_k = k * dilation - padding. Forward:
// out[b, t] = bias + sum_k W_k in[b, t + shift_k]; backward (input gradient): d_in[b, t] =
// sum_k W_k^T d_out[b, t - shift_k]. The centre tap is one GEMM over every row (it overwrites,
// with the bias fused); each other tap is a strided-batched GEMM over the rows whose partner frame
// lies inside the sample (the rest meet zero padding). A is read in place: at the tiny and stem
// widths this ran 2.3-2.8x faster than im2col + one GEMM, which writes the 3x larger columns and
// packs them again.
void shifted_taps(Context& ctx, const Conv1dShape& s, bool forward, const Tensor& dst,
                  const Tensor& src, const Tensor& weight, const Tensor& bias) {
  const int T = s.length_in, ci = s.channels_in, co = s.channels_out;
  const int dst_c = forward ? co : ci, src_c = forward ? ci : co;
  const int centre = s.padding / s.dilation;
  auto shape = [&](size_t rows) {
    GemmShape g = forward ? dense_gemm(Trans::no, Trans::yes, rows, co, ci)
                          : dense_gemm(Trans::no, Trans::no, rows, ci, co);
    g.ldb = size_t(s.kernel) * ci;
    return g;
  };
  auto tap_weight = [&](int k) { return from(weight, int64_t{k} * ci, "conv1d tap weight"); };
  gemm(ctx, shape(size_t(s.batch) * T), 1.0f, src, tap_weight(centre), 0.0f, dst, bias);
  for (int k = 0; k < s.kernel; ++k) {
    if (k == centre) continue;
    // dst row t meets src row t + shift.
    const int shift = (k * s.dilation - s.padding) * (forward ? 1 : -1);
    const int t0 = std::max(0, -shift), t1 = std::min(T, T - shift);
    if (t1 <= t0) continue;
    gemm_strided_batched(ctx, shape(t1 - t0), 1.0f,
                         from(src, int64_t{t0 + shift} * src_c, "conv1d shifted rows"),
                         size_t(T) * src_c, tap_weight(k), 0, 1.0f,
                         from(dst, int64_t{t0} * dst_c, "conv1d shifted output"),
                         size_t(T) * dst_c, s.batch);
  }
}

}  // namespace

int Conv1dShape::length_out() const {
  const int span = length_in + 2 * padding - dilation * (kernel - 1) - 1;
  return span < 0 || stride < 1 ? 0 : span / stride + 1;
}

size_t conv1d_workspace_size(const Conv1dShape& s) {
  if (is_pointwise(s)) return 0;
  return size_t(s.batch) * size_t(s.length_out()) * size_t(s.kernel) * size_t(s.channels_in);
}

void conv1d_forward(Context& ctx, const Conv1dShape& s, const Tensor& out, const Tensor& in,
                    const Tensor& weight, const Tensor& bias, const Tensor& workspace) {
  check_conv("conv1d_forward", s, out, in, weight, bias, workspace);
  if (is_pointwise(s)) {
    linear_forward(ctx, out, in, as_matrix(weight), bias);
    return;
  }
  if (has_centre_tap(s)) {
    shifted_taps(ctx, s, true, out, in, weight, bias);
    return;
  }
  const Tensor col = columns(s, workspace);
  im2col(ctx, s, col, in);
  linear_forward(ctx, out, col, as_matrix(weight), bias);
}

void conv1d_backward(Context& ctx, const Conv1dShape& s, const Tensor& d_in, const Tensor& d_weight,
                     const Tensor& d_bias, const Tensor& d_out, const Tensor& in,
                     const Tensor& weight, const Tensor& workspace) {
  const char* op = "conv1d_backward";
  check_conv(op, s, d_out, in, weight, d_bias, workspace);
  if (!d_in.empty()) require_shape(d_in, in.shape, op);
  if (!d_weight.empty()) require_shape(d_weight, weight.shape, op);
  const Tensor dw = d_weight.empty() ? d_weight : as_matrix(d_weight);
  if (is_pointwise(s)) {
    linear_backward(ctx, d_in, dw, d_bias, d_out, in, as_matrix(weight));
    return;
  }
  // The columns of `in` feed the weight gradient, then the same workspace receives the column
  // gradient (linear_backward writes d_in last), which col2im gathers into d_in; with a centre
  // tap the input gradient comes from the tap GEMMs instead.
  const Tensor col = columns(s, workspace);
  im2col(ctx, s, col, in);
  const bool taps = has_centre_tap(s);
  linear_backward(ctx, d_in.empty() || taps ? Tensor{} : col, dw, d_bias, d_out, col,
                  as_matrix(weight));
  if (d_in.empty()) return;
  if (taps)
    shifted_taps(ctx, s, false, d_in, d_out, weight, Tensor{});
  else
    launch_lowering(ctx, "conv1d_col2im", s, d_in, col, size_t(s.batch) * s.length_in);
}

}  // namespace coamd::ops
