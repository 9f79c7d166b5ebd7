#include "ref/transformer_block.h"

#include "ref/activation.h"
#include "ref/attention.h"
#include "ref/dropout.h"
#include "ref/layernorm.h"
#include "ref/linear.h"
#include "ref/modulate.h"

namespace coamd::ref {
namespace {

using ops::Activation;

ops::AttentionShape attention_shape(const models::TransformerBlockConfig& config, const Mat& x,
                                    const Mat& c) {
  const auto batch = static_cast<int>(c.rows());
  return {batch, static_cast<int>(x.rows() / batch), config.heads, config.head_dim(), 0};
}

Mat chunk(const Mat& ada, int j) {
  const int64_t width = ada.cols() / 6;
  return ada.middleCols(j * width, width);
}

Mat reshaped(const Vec& v, int64_t rows) {
  return Eigen::Map<const Mat>(v.data(), rows, v.size() / rows);
}
Vec flat(const Mat& m) { return Eigen::Map<const Vec>(m.data(), m.size()); }

}  // namespace

const std::vector<TransformerBlockLinear>& transformer_block_linears() {
  using P = TransformerBlockParams;
  static const std::vector<TransformerBlockLinear> linears = {
      {"adaln", &P::ada_w, &P::ada_b}, {"q", &P::q_w, &P::q_b},       {"k", &P::k_w, &P::k_b},
      {"v", &P::v_w, &P::v_b},         {"out", &P::o_w, &P::o_b},     {"fc1", &P::fc1_w, &P::fc1_b},
      {"fc2", &P::fc2_w, &P::fc2_b}};
  return linears;
}

TransformerBlockForward transformer_block_forward(const models::TransformerBlockConfig& config,
                                                  const TransformerBlockParams& p, const Mat& x,
                                                  const Mat& c, const std::vector<int>& lengths,
                                                  uint64_t seed) {
  const auto shape = attention_shape(config, x, c);
  TransformerBlockForward f;
  f.s = reshaped(activation_forward(Activation::silu, flat(c)), c.rows());
  f.ada = linear_forward(f.s, p.ada_w, p.ada_b);
  auto n1 = layernorm_forward(x, Vec(), Vec(), config.eps);
  f.ln1 = n1.out, f.mean1 = n1.mean, f.rstd1 = n1.rstd;
  f.h1 = modulate_forward(f.ln1, chunk(f.ada, 0), chunk(f.ada, 1));
  f.q = linear_forward(f.h1, p.q_w, p.q_b);
  f.k = linear_forward(f.h1, p.k_w, p.k_b);
  f.v = linear_forward(f.h1, p.v_w, p.v_b);
  f.drop = attention_dropout_scale(shape, config.attention_dropout, seed, 0);
  auto at = attention_forward(shape, f.q, f.k, f.v, lengths, f.drop);
  f.att = at.out, f.probs = at.probs;
  f.residual_drop = reshaped(dropout_forward(Vec::Ones(x.size()), config.residual_dropout,
                                             models::transformer_block_residual_seed(seed), 0),
                             x.rows());
  f.o = linear_forward(f.att, p.o_w, p.o_b).cwiseProduct(f.residual_drop);
  f.x1 = gate_residual_forward(x, f.o, chunk(f.ada, 2));
  auto n2 = layernorm_forward(f.x1, Vec(), Vec(), config.eps);
  f.ln2 = n2.out, f.mean2 = n2.mean, f.rstd2 = n2.rstd;
  f.h2 = modulate_forward(f.ln2, chunk(f.ada, 3), chunk(f.ada, 4));
  f.f1 = linear_forward(f.h2, p.fc1_w, p.fc1_b);
  f.g1 = reshaped(activation_forward(Activation::gelu, flat(f.f1)), x.rows());
  f.f2 = linear_forward(f.g1, p.fc2_w, p.fc2_b);
  f.out = gate_residual_forward(f.x1, f.f2, chunk(f.ada, 5));
  return f;
}

TransformerBlockBackward transformer_block_backward(const models::TransformerBlockConfig& config,
                                                    const Mat& d_y,
                                                    const TransformerBlockForward& f,
                                                    const TransformerBlockParams& p, const Mat& x,
                                                    const Mat& c) {
  const auto shape = attention_shape(config, x, c);
  TransformerBlockBackward b;
  // MLP branch.
  const auto gm = gate_residual_backward(d_y, f.f2, chunk(f.ada, 5));
  const auto l2 = linear_backward(gm.d_x, f.g1, p.fc2_w);
  const Vec d_f1 = activation_backward(Activation::gelu, flat(l2.d_in), flat(f.f1));
  const auto l1 = linear_backward(reshaped(d_f1, x.rows()), f.h2, p.fc1_w);
  const auto m2 = modulate_backward(l1.d_in, f.ln2, chunk(f.ada, 4));
  const Mat d_x1 = d_y + layernorm_backward(m2.d_x, f.x1, f.mean2, f.rstd2, Vec()).d_in;
  // Attention branch.
  const auto ga = gate_residual_backward(d_x1, f.o, chunk(f.ada, 2));
  const auto lo = linear_backward(ga.d_x.cwiseProduct(f.residual_drop), f.att, p.o_w);
  const auto ab = attention_backward(shape, lo.d_in, f.q, f.k, f.v, f.probs, f.drop);
  const auto lq = linear_backward(ab.d_q, f.h1, p.q_w);
  const auto lk = linear_backward(ab.d_k, f.h1, p.k_w);
  const auto lv = linear_backward(ab.d_v, f.h1, p.v_w);
  const auto m1 = modulate_backward(lq.d_in + lk.d_in + lv.d_in, f.ln1, chunk(f.ada, 1));
  b.d_x = d_x1 + layernorm_backward(m1.d_x, x, f.mean1, f.rstd1, Vec()).d_in;
  // Conditioning.
  Mat d_ada(c.rows(), f.ada.cols());
  d_ada << m1.d_shift, m1.d_scale, ga.d_gate, m2.d_shift, m2.d_scale, gm.d_gate;
  const auto la = linear_backward(d_ada, f.s, p.ada_w);
  b.d_c = reshaped(activation_backward(Activation::silu, flat(la.d_in), flat(c)), c.rows());
  b.grads = {la.d_weight, lq.d_weight, lk.d_weight, lv.d_weight, lo.d_weight, l1.d_weight,
             l2.d_weight, la.d_bias,   lq.d_bias,   lk.d_bias,   lv.d_bias,   lo.d_bias,
             l1.d_bias,   l2.d_bias};
  return b;
}

}  // namespace coamd::ref
