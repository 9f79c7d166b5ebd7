#include "ref/gru.h"

#include <algorithm>

namespace coamd::ref {
namespace {

Vec sigmoid(const Vec& x) { return (1.0 + (-x.array()).exp()).inverse(); }

// x W^T + b for one row; an empty bias is none.
Vec affine(const Mat& w, const Vec& b, const Vec& x) {
  Vec y = w * x;
  if (b.size() > 0) y += b;
  return y;
}

// The frames sample b visits, in the order it visits them.
std::vector<int> frames(int length, int T, bool reverse) {
  const int n = std::clamp(length, 0, T);
  std::vector<int> order(n);
  for (int k = 0; k < n; ++k) order[k] = reverse ? n - 1 - k : k;
  return order;
}

// One step's values, kept for the backward.
struct Step {
  Vec h_prev, r, z, n, hn;  // hn = W_hn h_prev + b_hn
};

Step step(const GruParams& p, const Vec& x, const Vec& h) {
  const int H = static_cast<int>(h.size());
  const Vec gx = affine(p.weight_ih, p.bias_ih, x), gh = affine(p.weight_hh, p.bias_hh, h);
  Step s;
  s.h_prev = h;
  s.r = sigmoid(gx.segment(0, H) + gh.segment(0, H));
  s.z = sigmoid(gx.segment(H, H) + gh.segment(H, H));
  s.hn = gh.segment(2 * H, H);
  s.n = (gx.segment(2 * H, H) + s.r.cwiseProduct(s.hn)).array().tanh();
  return s;
}

// h' = (1 - z) n + z h
Vec next_state(const Step& s) {
  return (1.0 - s.z.array()) * s.n.array() + s.z.array() * s.h_prev.array();
}

}  // namespace

GruForward gru_forward(const Mat& in, const std::vector<int>& lengths, const Mat& h0,
                       const GruParams& p, bool reverse) {
  const int B = static_cast<int>(h0.rows()), H = static_cast<int>(h0.cols());
  const int T = static_cast<int>(in.rows()) / B;
  GruForward f{Mat::Zero(B * T, H), h0};
  for (int b = 0; b < B; ++b) {
    Vec h = h0.row(b).transpose();
    for (int t : frames(lengths[b], T, reverse)) {
      h = next_state(step(p, in.row(b * T + t).transpose(), h));
      f.out.row(b * T + t) = h.transpose();
    }
    f.final.row(b) = h.transpose();
  }
  return f;
}

GruBackward gru_backward(const Mat& d_out, const Mat& d_final, const Mat& in,
                         const std::vector<int>& lengths, const Mat& h0, const GruParams& p,
                         bool reverse) {
  const int B = static_cast<int>(h0.rows()), H = static_cast<int>(h0.cols());
  const int T = static_cast<int>(in.rows()) / B;
  GruBackward g;
  g.d_in = Mat::Zero(in.rows(), in.cols());
  g.d_h0 = Mat::Zero(B, H);
  g.d_params = {Mat::Zero(3 * H, in.cols()), Mat::Zero(3 * H, H), Vec::Zero(3 * H),
                Vec::Zero(3 * H)};
  for (int b = 0; b < B; ++b) {
    const std::vector<int> order = frames(lengths[b], T, reverse);
    std::vector<Step> steps;
    Vec h = h0.row(b).transpose();
    for (int t : order) {
      steps.push_back(step(p, in.row(b * T + t).transpose(), h));
      h = next_state(steps.back());
    }
    Vec dh = d_final.size() > 0 ? Vec(d_final.row(b).transpose()) : Vec::Zero(H);
    for (int k = static_cast<int>(order.size()) - 1; k >= 0; --k) {
      const int t = order[k];
      const Step& s = steps[k];
      if (d_out.size() > 0) dh += d_out.row(b * T + t).transpose();
      const Vec dn = dh.cwiseProduct(Vec::Ones(H) - s.z);
      const Vec dz = dh.cwiseProduct(s.h_prev - s.n);
      const Vec dn_pre = dn.array() * (1.0 - s.n.array().square());
      Vec dgx(3 * H), dgh(3 * H);
      dgx << dn_pre.cwiseProduct(s.hn).array() * s.r.array() * (1.0 - s.r.array()),
          dz.array() * s.z.array() * (1.0 - s.z.array()), dn_pre;
      dgh << dgx.head(2 * H), dn_pre.cwiseProduct(s.r);
      const Vec x = in.row(b * T + t).transpose();
      g.d_in.row(b * T + t) = (p.weight_ih.transpose() * dgx).transpose();
      g.d_params.weight_ih += dgx * x.transpose();
      g.d_params.weight_hh += dgh * s.h_prev.transpose();
      g.d_params.bias_ih += dgx;
      g.d_params.bias_hh += dgh;
      dh = dh.cwiseProduct(s.z) + p.weight_hh.transpose() * dgh;
    }
    g.d_h0.row(b) = dh.transpose();
  }
  return g;
}

}  // namespace coamd::ref
