// Double reference of the post-norm encoder layer (models/encoder_layer.h): same formula, config,
// parameter names and dropout streams, composed of the other ref:: functions.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "models/encoder_layer.h"
#include "ref/ref.h"

namespace coamd::ref {

// Parameters by full name ("<prefix>in_proj.weight", ... as models::encoder_layer_declare).
using NamedParams = std::map<std::string, Vec>;

// What the backward reads; out [B*L, W] is the result.
struct EncoderLayerForward {
  Mat qkv, att, probs, drop_att, o, r1, x1, f1, g1, gd, f2, r2, out;
  Vec mean1, rstd1, mean2, rstd2;
};
// x [B*L, W]; keys j >= lengths[b] masked; dropout off unless `train`.
EncoderLayerForward encoder_layer_forward(const models::EncoderLayerConfig& config,
                                          const NamedParams& params, const std::string& prefix,
                                          const Mat& x, const std::vector<int>& lengths,
                                          bool train, uint64_t seed, int first_site);
// Returns d_x; adds the parameter gradients to grads[name] (created as zeros when absent).
Mat encoder_layer_backward(const models::EncoderLayerConfig& config, const NamedParams& params,
                           const std::string& prefix, const Mat& d_y,
                           const EncoderLayerForward& fwd, const Mat& x,
                           const std::vector<int>& lengths, bool train, uint64_t seed,
                           int first_site, NamedParams& grads);

// Helpers shared by the model references: a named [rows, cols] weight, and gradient accumulation.
Mat named_matrix(const NamedParams& params, const std::string& name, int64_t cols);
void add_grad(NamedParams& grads, const std::string& name, const Vec& g);
inline Vec flat_of(const Mat& m) { return Eigen::Map<const Vec>(m.data(), m.size()); }
inline Mat rows_of(const Vec& v, int64_t cols) {
  return Eigen::Map<const Mat>(v.data(), v.size() / cols, cols);
}

}  // namespace coamd::ref
