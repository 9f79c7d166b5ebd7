#include "op_test.h"
#include "ref/optimizer.h"
#include "train/optimizer.h"
#include "train/schedule.h"

namespace coamd::test {
namespace {

using train::AdamW;
using train::AdamWConfig;
using train::LrSchedule;

// float AdamW against double over a few steps: each step rounds a handful of times (relative
// ~1e-7, NMSE ~1e-14); m / sqrt(v) amplifies nothing since |g| >> eps. Bound 1e-10.
constexpr double kBound = 1e-10;

// Odd shapes so that the store has padding between entries and at the end.
ParamStore make_store() {
  ParamStore store;
  for (const Shape& s : std::vector<Shape>{{17, 3}, {5}, {1}, {65}, {4, 4}})
    store.add("p" + std::to_string(store.entries().size()), s);
  store.allocate(ctx());
  return store;
}

// The store's parameters (or gradients) without padding, entry after entry.
ref::Vec gather(const ParamStore& store, const Tensor& flat_tensor) {
  const std::vector<float> all = download(ctx(), flat_tensor);
  ref::Vec v(store.parameter_count());
  int64_t k = 0;
  for (const auto& e : store.entries())
    for (int64_t i = 0; i < shape_numel(e.shape); ++i) v[k++] = all[e.offset + i];
  return v;
}

void scatter(const ParamStore& store, const ref::Vec& v, bool grads) {
  int64_t k = 0;
  for (size_t i = 0; i < store.entries().size(); ++i) {
    const Tensor t = grads ? store.grad(i) : store.param(i);
    std::vector<float> host(static_cast<size_t>(t.numel()));
    for (auto& x : host) x = static_cast<float>(v[k++]);
    upload(ctx(), t, host);
  }
}

// Fails if any padding element of a flat buffer laid out like `store` is not exactly zero.
void expect_padding_zero(const ParamStore& store, const Tensor& flat_tensor) {
  const std::vector<float> all = download(ctx(), flat_tensor);
  std::vector<bool> used(all.size(), false);
  for (const auto& e : store.entries())
    for (int64_t i = 0; i < shape_numel(e.shape); ++i) used[e.offset + i] = true;
  int64_t nonzero = 0;
  for (size_t i = 0; i < all.size(); ++i)
    if (!used[i] && all[i] != 0.0f) ++nonzero;
  EXPECT_EQ(nonzero, 0) << "padding of '" << flat_tensor.name << "' was written";
}

struct Case {
  const char* name;
  AdamWConfig config;
};

TEST(AdamW, MatchesReferenceOverSeveralSteps) {
  const std::vector<Case> cases = {
      {"plain", {0.9f, 0.99f, 1e-8f, 0.0f, 0.0f}},
      {"weight_decay", {0.9f, 0.999f, 1e-8f, 0.05f, 0.0f}},
      {"clipped", {0.8f, 0.99f, 1e-6f, 1e-5f, 0.5f}},  // norms ~5: clipping active every step
      {"clip_inactive", {0.9f, 0.99f, 1e-8f, 0.0f, 1e3f}},
  };
  LrSchedule schedule{1e-2f, 2, LrSchedule::multistep, {4}, 0.5f, 0, 0.0f};
  for (const Case& c : cases) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(std::string(c.name) + " seed=" + std::to_string(seed));
    ParamStore store = make_store();
    const int64_t n = store.parameter_count();
    ref::AdamWState want{random_vec(n, seed), ref::Vec::Zero(n), ref::Vec::Zero(n), 0};
    scatter(store, want.param, false);
    AdamW adamw(ctx(), store, c.config);
    for (int step = 0; step < 6; ++step) {
      const ref::Vec g = random_vec(n, seed + 1 + step);
      scatter(store, g, true);
      const float lr = schedule.at(step);
      adamw.step(ctx(), lr);
      ref::adamw_step(want, g, c.config, lr);
    }
    EXPECT_EQ(adamw.steps(), 6);
    expect_nmse(gather(store, store.flat_params()), want.param, kBound, "params");
    expect_nmse(gather(store, adamw.m()), want.m, kBound, "m");
    expect_nmse(gather(store, adamw.v()), want.v, kBound, "v");
    for (const Tensor& t : {store.flat_params(), store.flat_grads(), adamw.m(), adamw.v()})
      expect_padding_zero(store, t);
  }
}

TEST(AdamW, ResumesFromRestoredMomentsAndStepCount) {
  const AdamWConfig config{0.9f, 0.99f, 1e-8f, 0.01f, 0.0f};
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  ParamStore store = make_store();
  const int64_t n = store.parameter_count();
  ref::AdamWState want{random_vec(n, seed), ref::Vec::Zero(n), ref::Vec::Zero(n), 0};
  scatter(store, want.param, false);
  AdamW first(ctx(), store, config);
  for (int step = 0; step < 3; ++step) {
    const ref::Vec g = random_vec(n, seed + 1 + step);
    scatter(store, g, true);
    first.step(ctx(), 1e-2f);
    ref::adamw_step(want, g, config, 1e-2);
  }
  AdamW resumed(ctx(), store, config);
  copy(ctx(), resumed.m(), first.m());
  copy(ctx(), resumed.v(), first.v());
  resumed.set_state(first.steps());
  const ref::Vec g = random_vec(n, seed + 10);
  scatter(store, g, true);
  resumed.step(ctx(), 1e-2f);
  ref::adamw_step(want, g, config, 1e-2);
  EXPECT_EQ(resumed.steps(), 4);
  expect_nmse(gather(store, store.flat_params()), want.param, kBound, "params");
}

TEST(AdamW, GradNormMatchesReference) {
  ParamStore store = make_store();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Vec g = random_vec(store.parameter_count(), seed);
  scatter(store, g, true);
  Guarded norm({1}, "norm");
  train::grad_norm(ctx(), store, norm);
  expect_nmse(norm.get(), ref::Vec::Constant(1, g.norm()), 1e-12, "grad_norm");
}

TEST(AdamW, InvalidConfigurationsAreErrors) {
  ParamStore store = make_store();
  EXPECT_THROW(AdamW(ctx(), store, AdamWConfig{1.0f, 0.99f}), Error);
  EXPECT_THROW(AdamW(ctx(), store, AdamWConfig{0.9f, 0.99f, 0.0f}), Error);
  ParamStore unallocated;
  unallocated.add("w", {3});
  EXPECT_THROW(AdamW(ctx(), unallocated, AdamWConfig{}), Error);
}

TEST(Ema, MatchesReference) {
  for (int n : kEdgeSizes) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("n=" + std::to_string(n) + " seed=" + std::to_string(seed));
    const ref::Vec e = random_vec(n, seed), p = random_vec(n, seed + 1);
    Guarded ema({n}, "ema"), params({n}, "params");
    ema.set(e);
    params.set(p);
    train::ema_update(ctx(), ema, params, 0.999f);
    expect_nmse(ema.get(), ref::ema_update(e, p, double(0.999f)), 1e-12, "ema");
  }
  Guarded a({4}, "a"), b({5}, "b");
  EXPECT_THROW(train::ema_update(ctx(), a, b, 0.9f), Error);
}

TEST(LrSchedule, WarmupThenMultistep) {
  // The autoencoder's schedule: 2e-4, 1000 warm-up steps, milestones 150k and 250k, gamma 0.05.
  const LrSchedule s{2e-4f, 1000, LrSchedule::multistep, {150000, 250000}, 0.05f, 0, 0.0f};
  EXPECT_FLOAT_EQ(s.at(0), 2e-4f / 1001);
  EXPECT_FLOAT_EQ(s.at(499), 2e-4f * 500 / 1001);
  EXPECT_FLOAT_EQ(s.at(999), 2e-4f * 1000 / 1001);
  EXPECT_FLOAT_EQ(s.at(1000), 2e-4f);
  EXPECT_FLOAT_EQ(s.at(149999), 2e-4f);
  EXPECT_FLOAT_EQ(s.at(150000), 1e-5f);
  EXPECT_FLOAT_EQ(s.at(249999), 1e-5f);
  EXPECT_FLOAT_EQ(s.at(250000), 5e-7f);
}

TEST(LrSchedule, ConstantAndCosine) {
  const LrSchedule constant{1e-4f, 0, LrSchedule::constant, {}, 0.1f, 0, 0.0f};
  EXPECT_FLOAT_EQ(constant.at(0), 1e-4f);
  EXPECT_FLOAT_EQ(constant.at(123456), 1e-4f);
  const LrSchedule cosine{1e-3f, 10, LrSchedule::cosine, {}, 0.1f, 110, 1e-5f};
  EXPECT_FLOAT_EQ(cosine.at(4), 1e-3f * 5 / 11);
  EXPECT_FLOAT_EQ(cosine.at(10), 1e-3f);
  EXPECT_FLOAT_EQ(cosine.at(60), (1e-3f + 1e-5f) / 2);  // half way: cos = 0
  EXPECT_NEAR(cosine.at(35), 1e-5 + (1e-3 - 1e-5) * 0.5 * (1 + std::cos(std::acos(-1.0) / 4)),
              1e-9);
  EXPECT_FLOAT_EQ(cosine.at(110), 1e-5f);
  EXPECT_FLOAT_EQ(cosine.at(500), 1e-5f);
}

}  // namespace
}  // namespace coamd::test
