// models::Evaluator against ref::evaluator_*: each tower's embeddings and every parameter gradient
// (with and without dropout; the other tower's gradients untouched), the reference gradients by
// finite differences, the initialisation, and input errors.
#include <cmath>
#include <vector>

#include "expect_error.h"
#include "model_test.h"
#include "models/evaluator.h"
#include "op_test.h"
#include "ref/evaluator.h"

namespace coamd::test {
namespace {

using models::Evaluator;
using models::EvaluatorConfig;

// Widths at and around the 16-float blocks of the kernels; every width differs, so a mixed-up
// dimension cannot pass.
EvaluatorConfig small_config() {
  EvaluatorConfig c;
  c.motion_dim = 7, c.movement = 17, c.motion_hidden = 15, c.word = 9, c.pos = 4;
  c.text_hidden = 16, c.embedding = 13, c.dropout = 0.3f;
  return c;
}

EvaluatorConfig tiny_config() {
  EvaluatorConfig c;
  c.motion_dim = 3, c.movement = 4, c.motion_hidden = 3, c.word = 3, c.pos = 2;
  c.text_hidden = 2, c.embedding = 2, c.dropout = 0.3f;
  return c;
}

// A zero gradient for every entry, for the references to add to.
ref::ParamMap zero_grads(const ParamStore& store) {
  ref::ParamMap g;
  for (const auto& e : store.entries()) g[e.name] = ref::Vec::Zero(shape_numel(e.shape));
  return g;
}

// Sets random parameters and gradient buffers; returns them (flat, the store's layout).
std::pair<ref::Vec, ref::Vec> randomise(const ParamStore& store, uint64_t seed) {
  const ref::Vec P = random_params(store, seed), G = random_vec(int64_t(store.size()), seed + 1);
  upload(ctx(), store.flat_params(), to_floats(P));
  upload(ctx(), store.flat_grads(), to_floats(G));
  return {P, G};
}

struct MotionBatch {
  int frames;
  std::vector<int> lengths;
  ref::Mat motion;
};

MotionBatch motion_batch(const EvaluatorConfig& c, uint64_t seed) {
  // Full, partial (9 frames: 2 steps, a remainder dropped), the shortest (one step).
  MotionBatch m{20, {20, 9, 4}, ref::Mat()};
  m.motion = random_mat(int64_t{3} * m.frames, c.motion_dim, seed);
  return m;
}

TEST(Evaluator, MotionTowerMatchesReference) {
  const EvaluatorConfig c = small_config();
  for (bool train : {false, true}) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("seed=" + std::to_string(seed) + " train=" + std::to_string(train));
    Evaluator ev(ctx(), c, seed);
    const ParamStore& store = ev.params();
    const auto [P, G] = randomise(store, seed + 1);
    const MotionBatch m = motion_batch(c, seed + 2);
    const Tensor& e = ev.encode_motion(to_floats(flat(m.motion)), m.frames, m.lengths, train, seed);
    const ref::ParamMap params = unpack_params(store, P);
    const ref::Mat want = ref::evaluator_motion(c, params, m.motion, m.frames, m.lengths, train, seed);
    expect_nmse(to_doubles(download(ctx(), e)), flat(want), 1e-10, "embeddings");
    const ref::Mat d = random_mat(3, c.embedding, seed + 3);
    Tensor d_e = make_tensor(ctx(), e.shape, "d_embedding");
    upload(ctx(), d_e, to_floats(flat(d)));
    ev.backward_motion(d_e);
    ref::ParamMap grads = zero_grads(store);
    ref::evaluator_motion(c, params, m.motion, m.frames, m.lengths, train, seed, &d, &grads);
    expect_grads_match(store, to_doubles(download(ctx(), store.flat_grads())) - G, grads, 1e-9);
  }
}

TEST(Evaluator, TextTowerMatchesReference) {
  const EvaluatorConfig c = small_config();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  Evaluator ev(ctx(), c, seed);
  const ParamStore& store = ev.params();
  const auto [P, G] = randomise(store, seed + 1);
  const int B = 4, tokens = 6;
  const std::vector<int> lengths = {6, 3, 1, 5};
  const ref::Mat words = random_mat(B * tokens, c.word, seed + 2);
  ref::Mat pos = ref::Mat::Zero(B * tokens, c.pos);  // one-hots
  for (int i = 0; i < B * tokens; ++i) pos(i, (seed + 3 * i) % c.pos) = 1;
  const Tensor& e = ev.encode_text(to_floats(flat(words)), to_floats(flat(pos)), tokens, lengths);
  const ref::ParamMap params = unpack_params(store, P);
  expect_nmse(to_doubles(download(ctx(), e)), flat(ref::evaluator_text(c, params, words, pos, lengths)),
              1e-10, "embeddings");
  const ref::Mat d = random_mat(B, c.embedding, seed + 3);
  Tensor d_e = make_tensor(ctx(), e.shape, "d_embedding");
  upload(ctx(), d_e, to_floats(flat(d)));
  ev.backward_text(d_e);
  ref::ParamMap grads = zero_grads(store);
  ref::evaluator_text(c, params, words, pos, lengths, &d, &grads);
  expect_grads_match(store, to_doubles(download(ctx(), store.flat_grads())) - G, grads, 1e-9);
}

TEST(Evaluator, ReferenceGradientsMatchFiniteDifferences) {
  const EvaluatorConfig c = tiny_config();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  Evaluator ev(ctx(), c, seed);
  const ParamStore& store = ev.params();
  const ref::Vec P = random_params(store, seed + 1);
  const MotionBatch m = motion_batch(c, seed + 2);
  const ref::Mat words = random_mat(2 * 3, c.word, seed + 3), pos = random_mat(2 * 3, c.pos, seed + 4);
  const std::vector<int> caption_lengths = {3, 1};
  const ref::Mat dm = random_mat(3, c.embedding, seed + 5), dt = random_mat(2, c.embedding, seed + 6);
  // Both towers in one scalar: sum <motion embeddings, dm> + <text embeddings, dt>, with dropout.
  auto loss = [&](const ref::Vec& v) {
    const ref::ParamMap p = unpack_params(store, v);
    return flat(ref::evaluator_motion(c, p, m.motion, m.frames, m.lengths, true, seed)).dot(flat(dm)) +
           flat(ref::evaluator_text(c, p, words, pos, caption_lengths)).dot(flat(dt));
  };
  const ref::ParamMap p = unpack_params(store, P);
  ref::ParamMap grads = zero_grads(store);
  ref::evaluator_motion(c, p, m.motion, m.frames, m.lengths, true, seed, &dm, &grads);
  ref::evaluator_text(c, p, words, pos, caption_lengths, &dt, &grads);
  expect_gradient(loss, P, pack_params(store, grads), 1e-6, "parameters");
}

TEST(Evaluator, DropoutIsSeededAndOffInEvaluation) {
  const EvaluatorConfig c = small_config();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  Evaluator ev(ctx(), c, seed);
  const MotionBatch m = motion_batch(c, seed + 1);
  const std::vector<float> motion = to_floats(flat(m.motion));
  auto embed = [&](bool train, uint64_t s) {
    return download(ctx(), ev.encode_motion(motion, m.frames, m.lengths, train, s));
  };
  const std::vector<float> a = embed(true, seed);
  EXPECT_EQ(embed(true, seed), a);
  EXPECT_NE(embed(true, seed + 1), a);
  EXPECT_EQ(embed(false, seed), embed(false, seed + 1));
}

TEST(Evaluator, InitialisationIsDeterministicAndScaled) {
  const EvaluatorConfig c = small_config();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  Evaluator a(ctx(), c, seed), b(ctx(), c, seed), other(ctx(), c, seed + 1);
  const auto values = [](const Evaluator& e) { return download(ctx(), e.params().flat_params()); };
  EXPECT_EQ(values(a), values(b));
  EXPECT_NE(values(a), values(other));
  const ref::ParamMap p = unpack_params(a.params(), to_doubles(values(a)));
  EXPECT_TRUE(p.at("motion.output_net.1.weight").isOnes());
  EXPECT_TRUE(p.at("text.output_net.1.bias").isZero());
  EXPECT_TRUE(p.at("movement.main.0.bias").isZero());
  // GRU weights within +-1/sqrt(H); Xavier-normal weights with std sqrt(2 / (fan_in + fan_out)).
  EXPECT_LE(p.at("text.gru.weight_hh_l0_reverse").cwiseAbs().maxCoeff(), 1 / std::sqrt(16.0));
  const ref::Vec& w = p.at("movement.main.3.weight");  // [17, 4, 17]: fans 68 + 68
  const double rms = std::sqrt(w.squaredNorm() / w.size());
  EXPECT_NEAR(rms, std::sqrt(2.0 / 136), 0.25 * std::sqrt(2.0 / 136));
}

TEST(Evaluator, BadInputsAreClearErrors) {
  const EvaluatorConfig c = small_config();
  Evaluator ev(ctx(), c, 1);
  const std::vector<float> motion(size_t(2) * 20 * c.motion_dim, 0.0f);
  expect_error([&] { ev.encode_motion(motion, 18, {18, 18}, false, 0); }, Status::invalid_argument,
               {"18", "multiple of 4"});
  expect_error([&] { ev.encode_motion(motion, 20, {20, 3}, false, 0); }, Status::invalid_argument,
               {"length 3", "sample 1", "[4, 20]"});
  expect_error([&] { ev.encode_motion(motion, 20, {20}, false, 0); }, Status::invalid_argument,
               {"1 motion lengths", "batch of 2"});
  expect_error([&] { ev.backward_text(Tensor()); }, Status::invalid_argument, {"encode_text"});
  const std::vector<float> words(size_t(2) * 5 * c.word), pos(size_t(3) * 5 * c.pos);
  expect_error([&] { ev.encode_text(words, pos, 5, {5, 5}); }, Status::invalid_argument,
               {"differ in batch"});
}

}  // namespace
}  // namespace coamd::test
