#include "ref/length_predictor.h"

#include <string>

#include "ref/activation.h"
#include "ref/dropout.h"
#include "ref/info_nce.h"
#include "ref/layernorm.h"

namespace coamd::ref {
namespace {

using ops::Activation;
std::string fc(size_t i) { return "fc" + std::to_string(i); }
std::string norm(size_t i) { return "norm" + std::to_string(i); }

}  // namespace

LengthPredictorForward length_predictor_forward(const models::LengthPredictorConfig& config,
                                                const ParamMap& p, const Mat& text, bool train,
                                                uint64_t seed) {
  LengthPredictorForward f;
  Mat x = text;
  const size_t last = config.hidden.size() - 1;
  for (size_t i = 0; i <= last; ++i) {
    LengthPredictorLayer l;
    l.lin = NamedLinear{p, fc(i)}.forward(x);
    const auto n = layernorm_forward(l.lin, param_vec(p, norm(i) + ".weight"), param_vec(p, norm(i) + ".bias"),
                                     config.eps);
    l.ln = n.out, l.mean = n.mean, l.rstd = n.rstd;
    l.act = rows_of(activation_forward(Activation::leaky_relu, flat_of(l.ln), config.slope), x.rows());
    const float p_drop = train && i < last ? config.dropout : 0.0f;
    l.drop = dropout_forward(Vec::Ones(l.act.size()), p_drop, seed, static_cast<uint64_t>(i) << 40);
    l.out = rows_of(flat_of(l.act).cwiseProduct(l.drop), x.rows());
    x = l.out;
    f.layers.push_back(l);
  }
  f.logits = NamedLinear{p, "out"}.forward(x);
  return f;
}

double length_predictor_loss(const models::LengthPredictorConfig& config, const ParamMap& p,
                             const Mat& text, const std::vector<int32_t>& targets, bool train,
                             uint64_t seed, ParamMap* grads) {
  const auto f = length_predictor_forward(config, p, text, train, seed);
  const double loss = cross_entropy_forward(f.logits, targets);
  if (!grads) return loss;
  ParamMap& g = *grads;
  const size_t last = config.hidden.size() - 1;
  Mat d = NamedLinear{p, "out"}.backward(g, cross_entropy_backward(f.logits, targets, 1.0), f.layers[last].out);
  for (size_t k = 0; k <= last; ++k) {
    const size_t i = last - k;
    const LengthPredictorLayer& l = f.layers[i];
    const Vec d_act = flat_of(d).cwiseProduct(l.drop);
    const Mat d_ln = rows_of(activation_backward(Activation::leaky_relu, d_act, flat_of(l.ln), config.slope), d.rows());
    const auto nb = layernorm_backward(d_ln, l.lin, l.mean, l.rstd, param_vec(p, norm(i) + ".weight"));
    add_grad(g, norm(i) + ".weight", nb.d_weight);
    add_grad(g, norm(i) + ".bias", nb.d_bias);
    d = NamedLinear{p, fc(i)}.backward(g, nb.d_in, i == 0 ? text : f.layers[i - 1].out);
  }
  return loss;
}

}  // namespace coamd::ref
