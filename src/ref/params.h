// Named parameters of the model references: flat values under the names the models give their
// ParamStore entries ("<prefix><layer>.weight"), so a test maps a store onto them one to one.
#pragma once

#include <map>
#include <string>

#include "ref/ref.h"

namespace coamd::ref {

using ParamMap = std::map<std::string, Vec>;

// The parameter as a row-major matrix of `rows` rows (weights [out, in]); throws if unknown.
Mat param_mat(const ParamMap& params, const std::string& name, int64_t rows);
// The same, shaped by its column count (the layer's input width) where that is the one at hand.
Mat named_matrix(const ParamMap& params, const std::string& name, int64_t cols);
const Vec& param_vec(const ParamMap& params, const std::string& name);
// grads[name] += g (flattened), starting from zero.
void add_grad(ParamMap& grads, const std::string& name, const Mat& g);
void add_grad(ParamMap& grads, const std::string& name, const Vec& g);

// The Linear layer "<name>.weight" [out, in], "<name>.bias" [out] of a ParamMap.
struct NamedLinear {
  const ParamMap& params;
  std::string name;
  Mat weight() const;
  Mat forward(const Mat& in) const;
  // Adds the parameter gradients to grads; returns d_in.
  Mat backward(ParamMap& grads, const Mat& d_out, const Mat& in) const;
};

// Rows of a flat vector as a matrix and back.
inline Mat rows_of(const Vec& v, int64_t rows) { return Eigen::Map<const Mat>(v.data(), rows, v.size() / rows); }
inline Mat cols_of(const Vec& v, int64_t cols) { return Eigen::Map<const Mat>(v.data(), v.size() / cols, cols); }
inline Vec flat_of(const Mat& m) { return Eigen::Map<const Vec>(m.data(), m.size()); }

}  // namespace coamd::ref
