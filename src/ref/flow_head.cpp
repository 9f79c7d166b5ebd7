#include "ref/flow_head.h"

#include "ref/activation.h"
#include "ref/layernorm.h"
#include "ref/modulate.h"
#include "ref/sinusoidal.h"

namespace coamd::ref {
namespace {

using ops::Activation;

using Linear = NamedLinear;

Mat act(Activation a, const Mat& in) { return rows_of(activation_forward(a, flat_of(in)), in.rows()); }
Mat act_back(Activation a, const Mat& d_out, const Mat& in) {
  return rows_of(activation_backward(a, flat_of(d_out), flat_of(in)), in.rows());
}
Mat chunk(const Mat& ada, int64_t width, int j) { return ada.middleCols(j * width, width); }
std::string block_name(const std::string& prefix, int i) { return prefix + "block" + std::to_string(i) + "."; }

}  // namespace

FlowHeadForward flow_head_forward(const models::FlowHeadConfig& config, const ParamMap& p,
                                  const std::string& prefix, const Mat& x_t, const Vec& t,
                                  const Mat& z) {
  const int64_t H = config.width;
  FlowHeadForward f;
  f.t_freq = timestep_embedding(t, config.frequency_dim);
  f.t1 = Linear{p, prefix + "time.fc1"}.forward(f.t_freq);
  f.t1s = act(Activation::silu, f.t1);
  f.y = Linear{p, prefix + "time.fc2"}.forward(f.t1s) + Linear{p, prefix + "cond"}.forward(z);
  f.sy = act(Activation::silu, f.y);
  f.x0 = Linear{p, prefix + "input"}.forward(x_t);
  Mat x = f.x0;
  for (int i = 0; i < config.blocks; ++i) {
    const std::string b = block_name(prefix, i);
    FlowHeadBlockForward k;
    k.ada = Linear{p, b + "adaln"}.forward(f.sy);
    auto n = layernorm_forward(x, param_vec(p, b + "norm.weight"), param_vec(p, b + "norm.bias"), config.eps);
    k.ln = n.out, k.mean = n.mean, k.rstd = n.rstd;
    k.h = modulate_forward(k.ln, chunk(k.ada, H, 0), chunk(k.ada, H, 1));
    k.f1 = Linear{p, b + "fc1"}.forward(k.h);
    k.a1 = act(Activation::silu, k.f1);
    k.f2 = Linear{p, b + "fc2"}.forward(k.a1);
    k.out = gate_residual_forward(x, k.f2, chunk(k.ada, H, 2));
    x = k.out;
    f.blocks.push_back(k);
  }
  f.final_ada = Linear{p, prefix + "final.adaln"}.forward(f.sy);
  auto n = layernorm_forward(x, Vec(), Vec(), config.eps);
  f.ln_f = n.out, f.mean_f = n.mean, f.rstd_f = n.rstd;
  f.hf = modulate_forward(f.ln_f, chunk(f.final_ada, H, 0), chunk(f.final_ada, H, 1));
  f.v = Linear{p, prefix + "out"}.forward(f.hf);
  return f;
}

FlowHeadBackward flow_head_backward(const models::FlowHeadConfig& config, const ParamMap& p,
                                    const std::string& prefix, const Mat& d_v,
                                    const FlowHeadForward& f, const Mat& x_t, const Mat& z) {
  const int64_t H = config.width;
  FlowHeadBackward r;
  ParamMap& g = r.grads;
  const auto input_of = [&](int i) -> const Mat& { return i == 0 ? f.x0 : f.blocks[i - 1].out; };
  const Mat d_hf = Linear{p, prefix + "out"}.backward(g, d_v, f.hf);
  const auto mf = modulate_backward(d_hf, f.ln_f, chunk(f.final_ada, H, 1));
  Mat d_x = layernorm_backward(mf.d_x, input_of(config.blocks), f.mean_f, f.rstd_f, Vec()).d_in;
  Mat d_final(d_v.rows(), 2 * H);
  d_final << mf.d_shift, mf.d_scale;
  Mat d_sy = Linear{p, prefix + "final.adaln"}.backward(g, d_final, f.sy);
  for (int i = config.blocks - 1; i >= 0; --i) {
    const std::string b = block_name(prefix, i);
    const FlowHeadBlockForward& k = f.blocks[i];
    const auto gr = gate_residual_backward(d_x, k.f2, chunk(k.ada, H, 2));
    const Mat d_a1 = Linear{p, b + "fc2"}.backward(g, gr.d_x, k.a1);
    const Mat d_h = Linear{p, b + "fc1"}.backward(g, act_back(Activation::silu, d_a1, k.f1), k.h);
    const auto mb = modulate_backward(d_h, k.ln, chunk(k.ada, H, 1));
    const auto lb = layernorm_backward(mb.d_x, input_of(i), k.mean, k.rstd, param_vec(p, b + "norm.weight"));
    add_grad(g, b + "norm.weight", lb.d_weight);
    add_grad(g, b + "norm.bias", lb.d_bias);
    d_x += lb.d_in;
    Mat d_ada(d_v.rows(), 3 * H);
    d_ada << mb.d_shift, mb.d_scale, gr.d_gate;
    d_sy += Linear{p, b + "adaln"}.backward(g, d_ada, f.sy);
  }
  Linear{p, prefix + "input"}.backward(g, d_x, x_t);
  const Mat d_y = act_back(Activation::silu, d_sy, f.y);
  r.d_z = Linear{p, prefix + "cond"}.backward(g, d_y, z);
  const Mat d_t1s = Linear{p, prefix + "time.fc2"}.backward(g, d_y, f.t1s);
  Linear{p, prefix + "time.fc1"}.backward(g, act_back(Activation::silu, d_t1s, f.t1), f.t_freq);
  return r;
}

}  // namespace coamd::ref
