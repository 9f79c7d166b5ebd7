// models::LengthPredictor against ref::length_predictor: the cross-entropy and every parameter
// gradient with and without dropout (the reference gradient by finite differences), probabilities
// against a softmax of the reference logits, and sampling by inverse CDF.
#include <cmath>
#include <vector>

#include "models/length_predictor.h"
#include "model_test.h"
#include "op_test.h"
#include "ops/philox.h"
#include "ref/length_predictor.h"
#include "runtime/error.h"

namespace coamd::test {
namespace {

using models::LengthPredictorConfig;

TEST(LengthPredictor, LossAndGradientsMatchReference) {
  const LengthPredictorConfig config{17, {33, 16, 15}, 50, 0.3f, 0.2f, 1e-5f};
  for (bool train : {false, true}) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " train=" + std::to_string(train));
    models::LengthPredictor lp(ctx(), config, seed);
    const ParamStore& store = lp.params();
    const ref::Vec P = random_vec(int64_t(store.size()), seed + 1, -0.5, 0.5);
    const ref::Vec grads0 = random_vec(int64_t(store.size()), seed + 2);
    upload(ctx(), store.flat_params(), to_floats(P));
    upload(ctx(), store.flat_grads(), to_floats(grads0));
    const int B = 9;
    const ref::Mat text = random_mat(B, config.input, seed + 3);
    std::vector<int32_t> targets;
    for (int b = 0; b < B; ++b) targets.push_back(b == 4 ? -1 : int32_t((seed + 7 * b) % 50));
    lp.forward(to_floats(flat(text)), std::vector<int>(targets.begin(), targets.end()), train, seed);
    lp.backward();
    ref::ParamMap grads;
    const double want = ref::length_predictor_loss(config, unpack_params(store, P), text, targets, train, seed, &grads);
    EXPECT_NEAR(lp.read_loss(), want, 1e-5 * std::abs(want));
    const ref::Vec got = to_doubles(download(ctx(), store.flat_grads())) - grads0;
    for (const auto& e : store.entries())
      expect_nmse(got.segment(e.offset, shape_numel(e.shape)), grads.at(e.name), 1e-9, "gradient of " + e.name);
  }
}

TEST(LengthPredictor, ReferenceGradientMatchesFiniteDifferences) {
  const LengthPredictorConfig config{5, {6, 4}, 7, 0.3f, 0.2f, 1e-5f};
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  models::LengthPredictor lp(ctx(), config, seed);
  const ParamStore& store = lp.params();
  const ref::Vec P = random_vec(int64_t(store.size()), seed + 1, -0.8, 0.8);
  const ref::Mat text = random_mat(3, config.input, seed + 2);
  const std::vector<int32_t> targets = {1, 6, 3};
  ref::ParamMap grads;
  ref::length_predictor_loss(config, unpack_params(store, P), text, targets, true, seed, &grads);
  ref::Vec flat_grads = ref::Vec::Zero(P.size());
  for (const auto& e : store.entries()) flat_grads.segment(e.offset, shape_numel(e.shape)) = grads.at(e.name);
  expect_gradient(
      [&](const ref::Vec& v) { return ref::length_predictor_loss(config, unpack_params(store, v), text, targets, true, seed); },
      P, flat_grads, 1e-6, "parameters");
}

TEST(LengthPredictor, ProbabilitiesAndSampling) {
  const LengthPredictorConfig config{8, {16, 8}, 50, 0.2f, 0.2f, 1e-5f};
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  models::LengthPredictor lp(ctx(), config, seed);
  const int B = 5;
  const ref::Mat text = random_mat(B, config.input, seed + 1);
  const std::vector<float> p = lp.probabilities(to_floats(flat(text)));
  const ref::Vec P = to_doubles(download(ctx(), lp.params().flat_params()));
  const ref::Mat logits = ref::length_predictor_forward(config, unpack_params(lp.params(), P), text, false, 0).logits;
  ref::Mat want = (logits.colwise() - logits.rowwise().maxCoeff()).array().exp();
  want = want.array().colwise() / want.rowwise().sum().array();
  expect_nmse(to_doubles(p), flat(want), 1e-10, "probabilities");
  const std::vector<int> drawn = lp.sample(to_floats(flat(text)), seed);
  for (int b = 0; b < B; ++b)
    EXPECT_EQ(drawn[b], models::sample_class(p.data() + b * 50, 50,
                                             ops::philox::uniform(ops::philox::stream_bits(seed, b))));
  EXPECT_TRUE(lp.sample(to_floats(flat(text)), seed) == drawn);
  // A network that always says 23 tokens.
  std::vector<float> zero(lp.params().size(), 0.0f);
  upload(ctx(), lp.params().flat_params(), zero);
  std::vector<float> bias(50, 0.0f);
  bias[23] = 40.0f;
  upload(ctx(), lp.params().param("out.bias"), bias);
  for (int c : lp.sample(to_floats(flat(text)), seed + 1)) EXPECT_EQ(c, 23);
  const float q[3] = {0.2f, 0.5f, 0.3f};
  EXPECT_EQ(models::sample_class(q, 3, 0.0f), 0);
  EXPECT_EQ(models::sample_class(q, 3, 0.69f), 1);
  EXPECT_EQ(models::sample_class(q, 3, 0.71f), 2);
  EXPECT_THROW(lp.forward(std::vector<float>(7), {1}, true, 0), Error);
  EXPECT_THROW(lp.forward(to_floats(flat(text)), {1, 2}, true, 0), Error);
  const LengthPredictorConfig back = LengthPredictorConfig::from_json(config.to_json());
  EXPECT_EQ(back.to_json(), config.to_json());
}

}  // namespace
}  // namespace coamd::test
