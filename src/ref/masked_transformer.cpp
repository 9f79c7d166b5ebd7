#include "ref/masked_transformer.h"

#include "ref/dropout.h"
#include "ref/sinusoidal.h"

namespace coamd::ref {
namespace {

std::string layer_name(const std::string& prefix, int l) { return prefix + "block" + std::to_string(l) + "."; }

TransformerBlockParams block_params(const ParamMap& p, const std::string& prefix) {
  TransformerBlockParams b;
  for (const auto& linear : transformer_block_linears()) {
    const NamedLinear named{p, prefix + linear.name};
    b.*linear.weight = named.weight();
    b.*linear.bias = param_vec(p, prefix + linear.name + ".bias");
  }
  return b;
}

}  // namespace

MaskedTransformerForward masked_transformer_forward(const models::MaskedTransformerConfig& config,
                                                    const ParamMap& p, const std::string& prefix,
                                                    const Mat& tokens, const Vec& keep,
                                                    const Vec& masked, const Mat& text,
                                                    const std::vector<int>& lengths, bool train,
                                                    uint64_t seed) {
  const int64_t B = text.rows(), N = tokens.rows(), L = N / B;
  MaskedTransformerForward f;
  const Vec& mask_token = param_vec(p, prefix + "mask_token");
  f.x_in = keep.asDiagonal() * tokens + masked * mask_token.transpose();
  Mat h = NamedLinear{p, prefix + "input"}.forward(f.x_in);
  const Mat pe = sinusoidal_positions(L, config.width);
  for (int64_t b = 0; b < B; ++b) h.middleRows(b * L, L) += pe;
  const float drop_p = train ? config.dropout : 0.0f;
  f.drop = dropout_forward(Vec::Ones(h.size()), drop_p, seed, 0);
  f.h = rows_of(flat_of(h).cwiseProduct(f.drop), N);
  f.c = NamedLinear{p, prefix + "cond"}.forward(text);
  const models::TransformerBlockConfig block = config.block(train);
  Mat x = f.h;
  for (int l = 0; l < config.layers; ++l) {
    f.blocks.push_back(block_params(p, layer_name(prefix, l)));
    f.inputs.push_back(x);
    f.fwd.push_back(transformer_block_forward(block, f.blocks[l], x, f.c, lengths,
                                              models::masked_transformer_layer_seed(seed, l)));
    x = f.fwd[l].out;
  }
  f.out = x;
  return f;
}

ParamMap masked_transformer_backward(const models::MaskedTransformerConfig& config,
                                     const ParamMap& p, const std::string& prefix, const Mat& d_out,
                                     const MaskedTransformerForward& f, const Vec& masked,
                                     const Mat& text, bool train) {
  ParamMap g;
  const models::TransformerBlockConfig block = config.block(train);
  Mat d_x = d_out, d_c = Mat::Zero(f.c.rows(), f.c.cols());
  for (int l = config.layers - 1; l >= 0; --l) {
    const auto b = transformer_block_backward(block, d_x, f.fwd[l], f.blocks[l], f.inputs[l], f.c);
    for (const auto& linear : transformer_block_linears()) {
      add_grad(g, layer_name(prefix, l) + linear.name + ".weight", b.grads.*linear.weight);
      add_grad(g, layer_name(prefix, l) + linear.name + ".bias", b.grads.*linear.bias);
    }
    d_c += b.d_c;
    d_x = b.d_x;
  }
  NamedLinear{p, prefix + "cond"}.backward(g, d_c, text);
  const Mat d_h = rows_of(flat_of(d_x).cwiseProduct(f.drop), d_x.rows());
  const Mat d_x_in = NamedLinear{p, prefix + "input"}.backward(g, d_h, f.x_in);
  add_grad(g, prefix + "mask_token", Vec(d_x_in.transpose() * masked));
  return g;
}

}  // namespace coamd::ref
