#include "ref/evaluator.h"

#include <string>

#include "ref/activation.h"
#include "ref/conv1d.h"
#include "ref/dropout.h"
#include "ref/gru.h"
#include "ref/layernorm.h"

namespace coamd::ref {
namespace {

using ops::Activation;

std::string gru_name(const std::string& prefix, const char* what, int direction) {
  return prefix + "gru." + what + "_l0" + (direction == 1 ? "_reverse" : "");
}

GruParams gru_params(const ParamMap& p, const std::string& prefix, int direction, int H) {
  return {param_mat(p, gru_name(prefix, "weight_ih", direction), 3 * H),
          param_mat(p, gru_name(prefix, "weight_hh", direction), 3 * H),
          param_vec(p, gru_name(prefix, "bias_ih", direction)),
          param_vec(p, gru_name(prefix, "bias_hh", direction))};
}

Mat leaky(const Mat& x, double slope) {
  return rows_of(activation_forward(Activation::leaky_relu, flat_of(x), slope), x.rows());
}
Mat leaky_backward(const Mat& d, const Mat& x, double slope) {
  return rows_of(activation_backward(Activation::leaky_relu, flat_of(d), flat_of(x), slope), x.rows());
}

// The BiGRU head on x [B * T, in] with `steps` per sample; with d_out, adds the parameter
// gradients to grads and returns the gradient of x (else an empty matrix).
struct HeadResult {
  Mat out, d_x;
};
HeadResult head(const models::EvaluatorConfig& c, const ParamMap& p, const std::string& prefix,
                const Mat& x, int B, const std::vector<int>& steps, int H, const Mat* d_out,
                ParamMap* grads) {
  const NamedLinear input{p, prefix + "input_emb"}, fc{p, prefix + "output_net.0"},
      proj{p, prefix + "output_net.3"};
  const Mat hidden = param_mat(p, prefix + "hidden", 2);
  const Mat emb = input.forward(x);
  GruForward f[2];
  Mat h0[2], cat(B, 2 * H);
  for (int d = 0; d < 2; ++d) {
    h0[d] = hidden.row(d).replicate(B, 1);
    f[d] = gru_forward(emb, steps, h0[d], gru_params(p, prefix, d, H), d == 1);
    cat.middleCols(d * H, H) = f[d].final;
  }
  const Mat mid = fc.forward(cat);
  const Vec& norm_w = param_vec(p, prefix + "output_net.1.weight");
  const auto ln = layernorm_forward(mid, norm_w, param_vec(p, prefix + "output_net.1.bias"), c.eps);
  const Mat act = leaky(ln.out, c.slope);
  HeadResult r{proj.forward(act), Mat()};
  if (!d_out) return r;
  ParamMap& g = *grads;
  const Mat d_ln = leaky_backward(proj.backward(g, *d_out, act), ln.out, c.slope);
  const auto lb = layernorm_backward(d_ln, mid, ln.mean, ln.rstd, norm_w);
  add_grad(g, prefix + "output_net.1.weight", lb.d_weight);
  add_grad(g, prefix + "output_net.1.bias", lb.d_bias);
  const Mat d_cat = fc.backward(g, lb.d_in, cat);
  Mat d_emb = Mat::Zero(emb.rows(), emb.cols()), d_hidden(2, H);
  for (int d = 0; d < 2; ++d) {
    const auto gb = gru_backward(Mat(), d_cat.middleCols(d * H, H), emb, steps, h0[d],
                                 gru_params(p, prefix, d, H), d == 1);
    add_grad(g, gru_name(prefix, "weight_ih", d), gb.d_params.weight_ih);
    add_grad(g, gru_name(prefix, "weight_hh", d), gb.d_params.weight_hh);
    add_grad(g, gru_name(prefix, "bias_ih", d), gb.d_params.bias_ih);
    add_grad(g, gru_name(prefix, "bias_hh", d), gb.d_params.bias_hh);
    d_hidden.row(d) = gb.d_h0.colwise().sum();
    d_emb += gb.d_in;
  }
  add_grad(g, prefix + "hidden", d_hidden);
  r.d_x = input.backward(g, d_emb, x);
  return r;
}

}  // namespace

Mat evaluator_motion(const models::EvaluatorConfig& c, const ParamMap& p, const Mat& motion,
                     int frames, const std::vector<int>& lengths, bool train, uint64_t seed,
                     const Mat* d_embedding, ParamMap* grads) {
  const int B = static_cast<int>(lengths.size()), M = c.movement, unit = c.kUnitLength;
  const ops::Conv1dShape c1{B, frames, c.motion_dim, M, 4, 2, 1, 1};
  const ops::Conv1dShape c2{B, frames / 2, M, M, 4, 2, 1, 1};
  const float drop = train ? c.dropout : 0.0f;
  const Vec& w1 = param_vec(p, "movement.main.0.weight");
  const Vec& w2 = param_vec(p, "movement.main.3.weight");
  const Vec d1 = dropout_forward(conv1d_forward(c1, flat_of(motion), w1, param_vec(p, "movement.main.0.bias")),
                                 drop, seed, 0);
  const Vec a1 = activation_forward(Activation::leaky_relu, d1, c.slope);
  const Vec d2 = dropout_forward(conv1d_forward(c2, a1, w2, param_vec(p, "movement.main.3.bias")), drop,
                                 seed, uint64_t{1} << 40);
  const Mat a2 = rows_of(activation_forward(Activation::leaky_relu, d2, c.slope), int64_t{B} * frames / unit);
  const NamedLinear out_net{p, "movement.out_net"};
  std::vector<int> steps(B);
  for (int b = 0; b < B; ++b) steps[b] = lengths[b] / unit;
  const HeadResult h = head(c, p, "motion.", out_net.forward(a2), B, steps, c.motion_hidden, d_embedding, grads);
  if (!d_embedding) return h.out;
  ParamMap& g = *grads;
  const Vec d_a2 = flat_of(out_net.backward(g, h.d_x, a2));
  const Vec d_c2 = dropout_backward(activation_backward(Activation::leaky_relu, d_a2, d2, c.slope), drop,
                                    seed, uint64_t{1} << 40);
  const Conv1dGrads g2 = conv1d_backward(c2, d_c2, a1, w2);
  add_grad(g, "movement.main.3.weight", g2.d_weight);
  add_grad(g, "movement.main.3.bias", g2.d_bias);
  const Vec d_c1 = dropout_backward(activation_backward(Activation::leaky_relu, g2.d_in, d1, c.slope), drop,
                                    seed, 0);
  const Conv1dGrads g1 = conv1d_backward(c1, d_c1, flat_of(motion), w1);
  add_grad(g, "movement.main.0.weight", g1.d_weight);
  add_grad(g, "movement.main.0.bias", g1.d_bias);
  return h.out;
}

Mat evaluator_text(const models::EvaluatorConfig& c, const ParamMap& p, const Mat& words,
                   const Mat& pos, const std::vector<int>& lengths, const Mat* d_embedding,
                   ParamMap* grads) {
  const NamedLinear pos_emb{p, "text.pos_emb"};
  const HeadResult h = head(c, p, "text.", words + pos_emb.forward(pos), static_cast<int>(lengths.size()),
                            lengths, c.text_hidden, d_embedding, grads);
  if (d_embedding) pos_emb.backward(*grads, h.d_x, pos);
  return h.out;
}

}  // namespace coamd::ref
