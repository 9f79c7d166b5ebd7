#include "ref/encoder_layer.h"

#include "ref/activation.h"
#include "ref/attention.h"
#include "ref/dropout.h"
#include "ref/layernorm.h"
#include "ref/linear.h"

namespace coamd::ref {
namespace {

using ops::Activation;

ops::AttentionShape attention_shape(const models::EncoderLayerConfig& c, const Mat& x,
                                    const std::vector<int>& lengths) {
  const auto batch = static_cast<int>(lengths.size());
  return {batch, static_cast<int>(x.rows() / batch), c.heads, c.head_dim(), 0};
}

// Dropout of `in` at a layer's site (the ops' stream layout), or `in` itself when off.
Mat site_dropout(const Mat& in, float p, uint64_t seed, int site) {
  if (p == 0.0f) return in;
  return rows_of(dropout_forward(flat_of(in), p, seed, models::encoder_layer_dropout_offset(site)),
                 in.cols());
}

}  // namespace

Mat named_matrix(const NamedParams& params, const std::string& name, int64_t cols) {
  return rows_of(params.at(name), cols);
}

void add_grad(NamedParams& grads, const std::string& name, const Vec& g) {
  auto it = grads.find(name);
  if (it == grads.end())
    grads.emplace(name, g);
  else
    it->second += g;
}

EncoderLayerForward encoder_layer_forward(const models::EncoderLayerConfig& c,
                                          const NamedParams& P, const std::string& prefix,
                                          const Mat& x, const std::vector<int>& lengths,
                                          bool train, uint64_t seed, int first_site) {
  const int64_t W = c.width, F = c.ffn;
  const float p = train ? c.dropout : 0.0f;
  const auto shape = attention_shape(c, x, lengths);
  const auto vec = [&](const char* n) { return P.at(prefix + n); };
  EncoderLayerForward f;
  f.qkv = linear_forward(x, named_matrix(P, prefix + "in_proj.weight", W), vec("in_proj.bias"));
  f.drop_att = attention_dropout_scale(shape, p, seed, models::encoder_layer_dropout_offset(first_site));
  const auto at = attention_forward(shape, f.qkv.leftCols(W), f.qkv.middleCols(W, W),
                                    f.qkv.rightCols(W), lengths, f.drop_att);
  f.att = at.out, f.probs = at.probs;
  f.o = linear_forward(f.att, named_matrix(P, prefix + "out_proj.weight", W), vec("out_proj.bias"));
  f.r1 = x + site_dropout(f.o, p, seed, first_site + 1);
  auto n1 = layernorm_forward(f.r1, vec("norm1.weight"), vec("norm1.bias"), c.eps);
  f.x1 = n1.out, f.mean1 = n1.mean, f.rstd1 = n1.rstd;
  f.f1 = linear_forward(f.x1, named_matrix(P, prefix + "linear1.weight", W), vec("linear1.bias"));
  f.g1 = rows_of(activation_forward(Activation::gelu, flat_of(f.f1)), F);
  f.gd = site_dropout(f.g1, p, seed, first_site + 2);
  f.f2 = linear_forward(f.gd, named_matrix(P, prefix + "linear2.weight", F), vec("linear2.bias"));
  f.r2 = f.x1 + site_dropout(f.f2, p, seed, first_site + 3);
  auto n2 = layernorm_forward(f.r2, vec("norm2.weight"), vec("norm2.bias"), c.eps);
  f.out = n2.out, f.mean2 = n2.mean, f.rstd2 = n2.rstd;
  return f;
}

Mat encoder_layer_backward(const models::EncoderLayerConfig& c, const NamedParams& P,
                           const std::string& prefix, const Mat& d_y,
                           const EncoderLayerForward& f, const Mat& x,
                           const std::vector<int>& lengths, bool train, uint64_t seed,
                           int first_site, NamedParams& G) {
  const int64_t W = c.width, F = c.ffn;
  const float p = train ? c.dropout : 0.0f;
  const auto shape = attention_shape(c, x, lengths);
  const auto linear_grads = [&](const char* name, const LinearGrads& g) {
    add_grad(G, prefix + name + ".weight", flat_of(g.d_weight));
    add_grad(G, prefix + name + ".bias", g.d_bias);
  };
  const auto norm_grads = [&](const char* name, const LayernormBackward& g) {
    add_grad(G, prefix + name + ".weight", g.d_weight);
    add_grad(G, prefix + name + ".bias", g.d_bias);
  };
  const auto n2 = layernorm_backward(d_y, f.r2, f.mean2, f.rstd2, P.at(prefix + "norm2.weight"));
  norm_grads("norm2", n2);
  const auto l2 = linear_backward(site_dropout(n2.d_in, p, seed, first_site + 3), f.gd,
                                  named_matrix(P, prefix + "linear2.weight", F));
  linear_grads("linear2", l2);
  const Mat d_g1 = site_dropout(l2.d_in, p, seed, first_site + 2);
  const Mat d_f1 = rows_of(activation_backward(Activation::gelu, flat_of(d_g1), flat_of(f.f1)), F);
  const auto l1 = linear_backward(d_f1, f.x1, named_matrix(P, prefix + "linear1.weight", W));
  linear_grads("linear1", l1);
  const auto n1 = layernorm_backward(l1.d_in + n2.d_in, f.r1, f.mean1, f.rstd1,
                                     P.at(prefix + "norm1.weight"));
  norm_grads("norm1", n1);
  const auto lo = linear_backward(site_dropout(n1.d_in, p, seed, first_site + 1), f.att,
                                  named_matrix(P, prefix + "out_proj.weight", W));
  linear_grads("out_proj", lo);
  const auto ab = attention_backward(shape, lo.d_in, f.qkv.leftCols(W), f.qkv.middleCols(W, W),
                                     f.qkv.rightCols(W), f.probs, f.drop_att);
  Mat d_qkv(x.rows(), 3 * W);
  d_qkv << ab.d_q, ab.d_k, ab.d_v;
  const auto li = linear_backward(d_qkv, x, named_matrix(P, prefix + "in_proj.weight", W));
  linear_grads("in_proj", li);
  return li.d_in + n1.d_in;
}

}  // namespace coamd::ref
