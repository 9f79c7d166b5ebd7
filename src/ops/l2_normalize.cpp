#include "ops/l2_normalize.h"

#include "ops/check.h"

namespace coamd::ops {
namespace {

struct Rows {
  int rows, cols;
};

Rows rows_of(const char* op, const Tensor& t, const Tensor& norm) {
  require(t.rank() >= 1 && t.dim(-1) > 0, std::string(op) + ": tensor '" + t.name + "' " +
                                              shape_string(t.shape) +
                                              " needs a non-empty last dimension");
  checked_int(op, t.numel());
  const Rows r{static_cast<int>(t.numel() / t.dim(-1)), static_cast<int>(t.dim(-1))};
  require_shape(norm, {r.rows}, op);
  return r;
}

}  // namespace

void l2_normalize_forward(Context& ctx, const Tensor& out, const Tensor& norm, const Tensor& in,
                          float eps) {
  const char* op = "l2_normalize_forward";
  require_same_numel(op, out, in);
  const Rows r = rows_of(op, in, norm);
  ctx.launch("l2_normalize", "l2_normalize_forward", Range::linear(r.rows), out, norm, in, r.rows,
             r.cols, eps);
}

void l2_normalize_backward(Context& ctx, const Tensor& d_in, const Tensor& d_out, const Tensor& out,
                           const Tensor& norm) {
  const char* op = "l2_normalize_backward";
  require_same_numel(op, d_in, out);
  require_same_numel(op, d_out, out);
  const Rows r = rows_of(op, out, norm);
  ctx.launch("l2_normalize", "l2_normalize_backward", Range::linear(r.rows), d_in, d_out, out, norm,
             r.rows, r.cols);
}

}  // namespace coamd::ops
