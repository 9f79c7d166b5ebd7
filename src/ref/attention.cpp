#include "ref/attention.h"

#include <cmath>

#include "ops/philox.h"
#include "ref/softmax.h"

namespace coamd::ref {
namespace {

// Visits every (batch, head) pair with the row offsets of its token block and its probabilities.
template <class F>
void for_each_head(const ops::AttentionShape& s, F&& f) {
  for (int b = 0; b < s.batch; ++b)
    for (int h = 0; h < s.heads; ++h)
      f(b, int64_t{b} * s.length, int64_t{h} * s.head_dim, (int64_t{b} * s.heads + h) * s.length);
}

Mat dropped(const Mat& p, const Mat& scale, int64_t row, int64_t L) {
  return scale.size() == 0 ? p : Mat(p.cwiseProduct(scale.block(row, 0, L, L)));
}

}  // namespace

Mat attention_dropout_scale(const ops::AttentionShape& s, float p, uint64_t seed, uint64_t offset) {
  if (p == 0.0f) return Mat();
  Mat m(int64_t{s.batch} * s.heads * s.length, s.length);
  for (int64_t i = 0; i < m.size(); ++i)
    m.data()[i] = ops::philox::uniform(ops::philox::stream_bits(seed, offset + i)) >= p
                      ? 1.0 / (1.0 - p)
                      : 0.0;
  return m;
}

AttentionForward attention_forward(const ops::AttentionShape& s, const Mat& q, const Mat& k,
                                   const Mat& v, const std::vector<int>& lengths,
                                   const Mat& dropout_scale) {
  const int64_t L = s.length, Dh = s.head_dim;
  const double scale = 1.0 / std::sqrt(static_cast<double>(Dh));
  AttentionForward f;
  f.out = Mat::Zero(q.rows(), q.cols());
  f.probs = Mat::Zero(int64_t{s.batch} * s.heads * L, L);
  for_each_head(s, [&](int b, int64_t tok, int64_t col, int64_t prow) {
    const Mat scores = scale * q.block(tok, col, L, Dh) * k.block(tok, col, L, Dh).transpose();
    const Mat p = softmax_masked_forward(scores, {lengths[b]}, static_cast<int>(L));
    f.probs.block(prow, 0, L, L) = p;
    f.out.block(tok, col, L, Dh) = dropped(p, dropout_scale, prow, L) * v.block(tok, col, L, Dh);
  });
  return f;
}

AttentionBackward attention_backward(const ops::AttentionShape& s, const Mat& d_out, const Mat& q,
                                     const Mat& k, const Mat& v, const Mat& probs,
                                     const Mat& dropout_scale) {
  const int64_t L = s.length, Dh = s.head_dim;
  const double scale = 1.0 / std::sqrt(static_cast<double>(Dh));
  AttentionBackward g{Mat(q.rows(), q.cols()), Mat(k.rows(), k.cols()), Mat(v.rows(), v.cols())};
  for_each_head(s, [&](int, int64_t tok, int64_t col, int64_t prow) {
    const Mat p = probs.block(prow, 0, L, L);
    const Mat d_o = d_out.block(tok, col, L, Dh);
    g.d_v.block(tok, col, L, Dh) = dropped(p, dropout_scale, prow, L).transpose() * d_o;
    Mat d_p = d_o * v.block(tok, col, L, Dh).transpose();
    if (dropout_scale.size() > 0) d_p = d_p.cwiseProduct(dropout_scale.block(prow, 0, L, L));
    const Mat d_s = scale * softmax_backward(d_p, p);
    g.d_q.block(tok, col, L, Dh) = d_s * k.block(tok, col, L, Dh);
    g.d_k.block(tok, col, L, Dh) = d_s.transpose() * q.block(tok, col, L, Dh);
  });
  return g;
}

}  // namespace coamd::ref
