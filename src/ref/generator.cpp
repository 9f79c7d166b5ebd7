#include "ref/generator.h"

#include <cmath>

#include "ops/philox.h"
#include "ref/dropout.h"
#include "ref/flow_head.h"
#include "ref/loss.h"
#include "ref/masked_transformer.h"

namespace coamd::ref {
namespace {

namespace philox = ops::philox;
using models::TokenRole;

double uniform_at(uint64_t seed, uint64_t e) { return philox::uniform(philox::stream_bits(seed, e)); }

}  // namespace

models::TrainingMask training_mask(const models::GeneratorConfig& config,
                                   const std::vector<int>& lengths, int length, uint64_t seed) {
  const double pi = std::acos(-1.0);
  const uint64_t s_ratio = philox::derive_seed(seed, models::kStreamMaskRatio),
                 s_order = philox::derive_seed(seed, models::kStreamOrder),
                 s_corrupt = philox::derive_seed(seed, models::kStreamCorrupt),
                 s_drop = philox::derive_seed(seed, models::kStreamTextDrop);
  models::TrainingMask mask;
  for (size_t b = 0; b < lengths.size(); ++b) {
    const int m = lengths[b];
    const double ratio = std::cos(pi / 2 * uniform_at(s_ratio, b));
    const int n = std::max(1, std::min(m, static_cast<int>(std::lround(m * ratio))));
    const uint64_t row = b * static_cast<uint64_t>(length);
    for (int l = 0; l < length; ++l) {
      if (l >= m) {
        mask.roles.push_back(TokenRole::padding);
        continue;
      }
      // Token l is masked iff fewer than n valid tokens come before it in the order.
      const double s = uniform_at(s_order, row + l);
      int before = 0;
      for (int j = 0; j < m; ++j) {
        const double sj = uniform_at(s_order, row + j);
        before += sj < s || (sj == s && j < l);
      }
      if (before >= n) {
        mask.roles.push_back(TokenRole::visible);
        continue;
      }
      const double c = uniform_at(s_corrupt, row + l);
      const double noise = config.corrupt_noise, to_mask = (1 - noise) * config.corrupt_mask;
      mask.roles.push_back(c < noise ? TokenRole::noise
                           : c < float(noise + to_mask) ? TokenRole::mask_token
                                                        : TokenRole::kept);
    }
    mask.text_dropped.push_back(uniform_at(s_drop, b) < config.cfg_drop);
  }
  return mask;
}

FlowPath flow_path(const Mat& x1, const Mat& x0, const Vec& t) {
  FlowPath f;
  f.u = x1 - x0;
  f.x_t = x0 + t.asDiagonal() * f.u;
  return f;
}

double generator_loss(const models::GeneratorConfig& config, const ParamMap& params,
                      const models::GeneratorBatch& batch, uint64_t seed, ParamMap* grads) {
  const int B = batch.batch, L = batch.length, D = config.transformer.channels,
            C = config.transformer.condition, K = config.multiplier;
  const int64_t N = int64_t{B} * L;
  const models::TrainingMask mask = ref::training_mask(config, batch.lengths, L, seed);
  const uint64_t s_noise = philox::derive_seed(seed, models::kStreamCorruptNoise);
  Mat tokens = Mat::Zero(N, D), text(B, C);
  Vec keep = Vec::Zero(N), masked = Vec::Zero(N);
  std::vector<int64_t> loss_rows;
  for (int64_t r = 0; r < N; ++r) {
    const TokenRole role = mask.roles[r];
    if (role == TokenRole::padding) continue;
    for (int c = 0; c < D; ++c)
      tokens(r, c) = role == TokenRole::noise ? philox::normal(s_noise, r * D + c) : batch.latents[r * D + c];
    keep[r] = role != TokenRole::mask_token;
    masked[r] = role == TokenRole::mask_token;
    if (models::in_loss(role)) loss_rows.push_back(r);
  }
  for (int b = 0; b < B; ++b)
    for (int c = 0; c < C; ++c) text(b, c) = mask.text_dropped[b] ? 0.0 : batch.text[size_t(b) * C + c];

  const uint64_t s_transformer = philox::derive_seed(seed, models::kStreamTransformer);
  const auto tf = masked_transformer_forward(config.transformer, params, "transformer.", tokens, keep,
                                             masked, text, batch.lengths, true, s_transformer);
  // Head row k n + i: copy k of loss token i.
  const int64_t n = static_cast<int64_t>(loss_rows.size()), M = n * K;
  Mat z(M, config.transformer.width), x1(M, D);
  for (int64_t j = 0; j < M; ++j) {
    const int64_t r = loss_rows[j % n];
    z.row(j) = tf.out.row(r);
    for (int c = 0; c < D; ++c) x1(j, c) = batch.latents[r * D + c];
  }
  const Vec t = uniform_noise(M, philox::derive_seed(seed, models::kStreamFlowTime), 0, 0, 1);
  const Mat x0 = rows_of(gaussian_noise(M * D, philox::derive_seed(seed, models::kStreamFlowNoise), 0, 0, 1), M);
  const FlowPath path = flow_path(x1, x0, t);
  const auto hf = flow_head_forward(config.head, params, "head.", path.x_t, t, z);
  const double loss = regression_loss_forward(ops::Regression::mse, hf.v, path.u, Vec(), 1.0);
  if (!grads) return loss;
  const Mat d_v = regression_loss_backward(ops::Regression::mse, hf.v, path.u, Vec(), 1.0, 1.0);
  auto hb = flow_head_backward(config.head, params, "head.", d_v, hf, path.x_t, z);
  Mat d_z = Mat::Zero(N, config.transformer.width);
  for (int64_t j = 0; j < M; ++j) d_z.row(loss_rows[j % n]) += hb.d_z.row(j);
  *grads = masked_transformer_backward(config.transformer, params, "transformer.", d_z, tf, masked,
                                       text, true);
  grads->insert(hb.grads.begin(), hb.grads.end());
  return loss;
}

Mat guided_velocity(const Mat& v_cond, const Mat& v_uncond, double scale) {
  return v_uncond + scale * (v_cond - v_uncond);
}

Mat ode_step(const VelocityField& v, const Mat& x, double t, double dt, models::OdeSolver solver) {
  const Mat v1 = v(x, t);
  if (solver == models::OdeSolver::euler) return x + dt * v1;
  return x + 0.5 * dt * (v1 + v(x + dt * v1, t + dt));
}

}  // namespace coamd::ref
