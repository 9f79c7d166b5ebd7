#include "ref/conv1d.h"

namespace coamd::ref {
namespace {

// Calls f(out_index, in_index, weight_index) for every product of the convolution that does not
// fall on the zero padding; forward and backward are the same walk.
template <class F>
void for_each_tap(const ops::Conv1dShape& s, F&& f) {
  const int t_out = s.length_out();
  for (int b = 0; b < s.batch; ++b)
    for (int to = 0; to < t_out; ++to)
      for (int o = 0; o < s.channels_out; ++o)
        for (int k = 0; k < s.kernel; ++k) {
          const int t = to * s.stride - s.padding + k * s.dilation;
          if (t < 0 || t >= s.length_in) continue;
          for (int c = 0; c < s.channels_in; ++c)
            f((int64_t(b) * t_out + to) * s.channels_out + o,
              (int64_t(b) * s.length_in + t) * s.channels_in + c,
              (int64_t(o) * s.kernel + k) * s.channels_in + c);
        }
}

}  // namespace

Vec conv1d_forward(const ops::Conv1dShape& s, const Vec& in, const Vec& weight, const Vec& bias) {
  Vec out = Vec::Zero(int64_t(s.batch) * s.length_out() * s.channels_out);
  for_each_tap(s, [&](int64_t o, int64_t i, int64_t w) { out[o] += weight[w] * in[i]; });
  if (bias.size() > 0)
    for (int64_t r = 0; r < out.size() / s.channels_out; ++r)
      out.segment(r * s.channels_out, s.channels_out) += bias;
  return out;
}

Conv1dGrads conv1d_backward(const ops::Conv1dShape& s, const Vec& d_out, const Vec& in,
                            const Vec& weight) {
  Conv1dGrads g{Vec::Zero(in.size()), Vec::Zero(weight.size()), Vec::Zero(s.channels_out)};
  for_each_tap(s, [&](int64_t o, int64_t i, int64_t w) {
    g.d_in[i] += weight[w] * d_out[o];
    g.d_weight[w] += in[i] * d_out[o];
  });
  for (int64_t r = 0; r < d_out.size() / s.channels_out; ++r)
    g.d_bias += d_out.segment(r * s.channels_out, s.channels_out);
  return g;
}

}  // namespace coamd::ref
