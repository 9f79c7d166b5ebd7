#include "ref/params.h"

#include "ref/linear.h"
#include "runtime/error.h"

namespace coamd::ref {

const Vec& param_vec(const ParamMap& params, const std::string& name) {
  const auto it = params.find(name);
  if (it == params.end()) fail(Status::invalid_argument, "reference: no parameter '" + name + "'");
  return it->second;
}

Mat param_mat(const ParamMap& params, const std::string& name, int64_t rows) {
  return rows_of(param_vec(params, name), rows);
}

Mat named_matrix(const ParamMap& params, const std::string& name, int64_t cols) {
  return cols_of(param_vec(params, name), cols);
}

void add_grad(ParamMap& grads, const std::string& name, const Vec& g) {
  auto it = grads.find(name);
  if (it == grads.end()) it = grads.emplace(name, Vec::Zero(g.size())).first;
  it->second += g;
}

void add_grad(ParamMap& grads, const std::string& name, const Mat& g) { add_grad(grads, name, flat_of(g)); }

Mat NamedLinear::weight() const {
  return param_mat(params, name + ".weight", param_vec(params, name + ".bias").size());
}

Mat NamedLinear::forward(const Mat& in) const {
  return linear_forward(in, weight(), param_vec(params, name + ".bias"));
}

Mat NamedLinear::backward(ParamMap& grads, const Mat& d_out, const Mat& in) const {
  const LinearGrads g = linear_backward(d_out, in, weight());
  add_grad(grads, name + ".weight", g.d_weight);
  add_grad(grads, name + ".bias", g.d_bias);
  return g.d_in;
}

}  // namespace coamd::ref
