// The host scheduler of guided generation and editing (generate/): the cosine schedule, the guided
// step (only the tokens predicted in it move, by gamma g / ||g||), the guidance gradient through
// decoder + recognizer against finite differences, CFG s = 1, determinism by seed, editing keeping
// the given tokens and frames bit-identical, bad input, and `coamd generate` / `coamd edit` end to
// end on tiny models saved by the test. The models are tiny and random (the generator's parameters
// drawn so that its velocity is not the zero of its init): these tests check the mechanics, not the
// quality of the motion.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "../models/model_test.h"
#include "data/bvh.h"
#include "data/npy.h"
#include "data/skeleton.h"
#include "eval/kinematics.h"
#include "generate/edit.h"
#include "generate/bundle.h"
#include "generate/generate.h"
#include "generate/pipeline.h"
#include "expect_error.h"
#include "gif_frames.h"
#include "io/atomic_file.h"
#include "io/safetensors.h"
#include "op_test.h"
#include "runtime/error.h"
#include "scratch.h"
#include "synth_fixture.h"
#include "train/ae_checkpoint.h"
#include "train/checkpoint.h"
#include "train/gen_checkpoint.h"
#include "train/gen_inputs.h"
#include "train/mar_checkpoint.h"

namespace coamd::test {
namespace {

using generate::GenerateOptions;
using generate::Request;

const std::vector<std::string> kCaptions = {"a person walks forward", "a person jumps up", "someone waves a hand"};

data::NormStats random_stats(uint64_t seed, int dims) {
  data::NormStats s;
  s.mean = to_floats(random_vec(dims, seed, -0.5, 0.5));
  s.std = to_floats(random_vec(dims, seed + 1, 0.5, 1.5));
  s.frames = 100;
  return s;
}

// Tiny random networks. The recognizer sees other statistics than the autoencoder unless `shared`,
// so the renormalisation between their spaces is on the tested path.
struct TinyModels {
  data::NormStats ae_stats, mar_stats;
  models::Autoencoder ae;
  models::Recognizer mar;
  models::Generator generator;
  TinyModels(uint64_t seed, bool shared)
      : ae_stats(random_stats(seed, 66)),
        mar_stats(shared ? ae_stats : random_stats(seed + 7, 66)),
        ae(ctx(), models::AeConfig::preset("tiny"), seed + 1),
        mar(ctx(), models::MarConfig::preset("tiny"), text::Vocabulary::build(kCaptions, nullptr), seed + 2),
        generator(ctx(), models::GeneratorConfig::preset("tiny"), seed + 3) {
    upload(ctx(), generator.params().flat_params(), to_floats(random_params(generator.params(), seed + 4)));
  }
  generate::Models models() { return {ae, ae_stats, mar, mar_stats, generator}; }
  int D() const { return generator.config().transformer.channels; }
};

GenerateOptions fast_options(uint64_t seed) {
  GenerateOptions o;
  o.steps = 4;
  o.flow.steps = 3;
  o.seed = seed;
  return o;
}

std::vector<float> random_latents(int n, uint64_t seed) { return to_floats(random_vec(n, seed, -1.0, 1.0)); }

double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  double d = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) d = std::max(d, double(std::abs(a[i] - b[i])));
  return d;
}

TEST(GenerateSchedule, SpecSequencesForFortyNineTokens) {
  EXPECT_EQ(generate::cosine_schedule(12, 49), (std::vector<int>{49, 49, 47, 45, 41, 37, 32, 26, 20, 14, 7, 1}));
  EXPECT_EQ(generate::cosine_schedule(18, 49),
            (std::vector<int>{49, 49, 48, 47, 46, 44, 42, 39, 36, 33, 30, 26, 22, 18, 13, 9, 5, 1}));
  EXPECT_EQ(generate::cosine_schedule(1, 9), std::vector<int>{9});
  EXPECT_EQ(generate::cosine_schedule(5, 1), std::vector<int>(5, 1));
  EXPECT_THROW(generate::cosine_schedule(0, 4), Error);
  EXPECT_THROW(generate::cosine_schedule(4, 0), Error);
}

class GenerateLoop : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { models_ = new TinyModels(fresh_seed(), false); }
  static void TearDownTestSuite() {
    delete models_;
    models_ = nullptr;
  }
  static TinyModels* models_;
};
TinyModels* GenerateLoop::models_ = nullptr;

// `guided` must be `plain` plus gamma g / (||g|| + 1e-8) on the open tokens of the request, g the
// gradient at the plain tokens, with the given tokens of the edit untouched in both.
void expect_one_guidance_step(TinyModels& t, const Request& r, const generate::Sample& plain,
                              const generate::Sample& guided, const GenerateOptions& o) {
  const int L = r.tokens, D = t.D();
  const auto text = generate::text_embeddings(ctx(), t.mar, {r.text});
  const auto g = generate::guidance_gradient(ctx(), t.models(), plain.latents, {L}, L, text, o.weights);
  double norm2 = 0;
  for (float v : g.gradient) norm2 += double(v) * v;
  ASSERT_GT(norm2, 0.0);
  ASSERT_EQ(guided.scores.size(), 1u);
  EXPECT_NEAR(guided.scores[0], g.score[0], 1e-5);
  for (int l = 0; l < L; ++l)
    for (int c = 0; c < D; ++c) {
      const size_t i = size_t(l) * D + c;
      if (!r.generate[l]) {
        ASSERT_EQ(plain.latents[i], r.latents[i]) << "token " << l;
        ASSERT_EQ(guided.latents[i], r.latents[i]) << "token " << l;
      } else {
        ASSERT_NEAR(guided.latents[i], plain.latents[i] + o.gamma * g.gradient[i] / (std::sqrt(norm2) + 1e-8), 1e-5)
            << "token " << l << " channel " << c;
      }
    }
  // The unguided loop did predict the open tokens.
  EXPECT_GT(max_abs_diff(plain.latents, r.latents), 1e-3);
}

// A single step (K = 1) predicts every open token once, so its one guidance update is the whole
// difference from the unguided run.
TEST_F(GenerateLoop, OneGuidedStepMovesOnlyItsPredictedTokens) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  TinyModels& t = *models_;
  const int L = 8;
  const Request r{kCaptions[0], L, random_latents(L * t.D(), seed), {0, 0, 1, 1, 1, 1, 0, 1}};
  GenerateOptions o = fast_options(seed);
  o.steps = 1;
  o.gamma = 0.5f;
  o.guidance = false;
  const auto plain = generate::generate(ctx(), t.models(), {r}, o).front();
  o.guidance = true;
  expect_one_guidance_step(t, r, plain, generate::generate(ctx(), t.models(), {r}, o).front(), o);
}

// Guidance once at the end (table 8, w/o autoregression): the loop runs unguided, then one update
// moves every generated token; here with the joint stream's weights only.
TEST_F(GenerateLoop, GuidanceOnceAtTheEndIsOneUpdateOfEveryGeneratedToken) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  TinyModels& t = *models_;
  const int L = 7;
  const Request r{kCaptions[2], L, random_latents(L * t.D(), seed), {1, 1, 0, 1, 1, 1, 1}};
  GenerateOptions o = fast_options(seed);
  o.weights = models::GuidanceWeights::joint_only();
  o.guidance = false;
  const auto plain = generate::generate(ctx(), t.models(), {r}, o).front();
  o.guidance = true;
  o.guidance_at_end = true;
  expect_one_guidance_step(t, r, plain, generate::generate(ctx(), t.models(), {r}, o).front(), o);
}

// g = dS/dz through decoder and recognizer (each sample at its own length, padded rows without
// gradient) against central differences along g / ||g|| and along a random direction; S rises
// along the normalised gradient.
TEST_F(GenerateLoop, GuidanceGradientMatchesFiniteDifferencesAndRaisesS) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  TinyModels& t = *models_;
  const int L = 7, D = t.D();
  const std::vector<int> lengths = {5, 7};
  const std::vector<float> z = random_latents(2 * L * D, seed);
  const auto text = generate::text_embeddings(ctx(), t.mar, {kCaptions[1], kCaptions[2]});
  const auto g = generate::guidance_gradient(ctx(), t.models(), z, lengths, L, text, {});
  for (int l = 5; l < L; ++l)
    for (int c = 0; c < D; ++c) ASSERT_EQ(g.gradient[size_t(l) * D + c], 0.0f) << "padded token " << l;
  const std::vector<float> random_dir = random_latents(2 * L * D, seed + 1);
  for (int b = 0; b < 2; ++b) {
    SCOPED_TRACE("sample " + std::to_string(b));
    const size_t first = size_t(b) * L * D, count = size_t(lengths[b]) * D;
    double norm2 = 0;
    for (size_t i = first; i < first + count; ++i) norm2 += double(g.gradient[i]) * g.gradient[i];
    ASSERT_GT(norm2, 0.0);
    for (int which = 0; which < 2; ++which) {
      std::vector<float> dir(z.size(), 0.0f);
      double dir_norm2 = 0;
      for (size_t i = first; i < first + count; ++i) {
        dir[i] = which == 0 ? g.gradient[i] : random_dir[i];
        dir_norm2 += double(dir[i]) * dir[i];
      }
      double analytic = 0;
      for (size_t i = first; i < first + count; ++i) {
        dir[i] = static_cast<float>(dir[i] / std::sqrt(dir_norm2));
        analytic += double(g.gradient[i]) * dir[i];
      }
      const double h = 0.02;
      auto moved = [&](double step) {
        std::vector<float> x = z;
        for (size_t i = 0; i < x.size(); ++i) x[i] += static_cast<float>(step * dir[i]);
        return generate::guidance_gradient(ctx(), t.models(), x, lengths, L, text, {}).score[b];
      };
      const double numeric = (moved(h) - moved(-h)) / (2 * h);
      EXPECT_NEAR(numeric, analytic, 0.05 * std::sqrt(norm2) + 1e-4) << (which == 0 ? "along g" : "random direction");
      if (which == 0) EXPECT_GT(moved(0.05), g.score[b]);
    }
  }
}

// v_u + 1 (v_c - v_u) is v_c: the ODE with s = 1 and the unconditional half equals the conditional
// path alone (up to float rounding of the mix), for both solvers.
TEST_F(GenerateLoop, CfgScaleOneIsTheConditionalVelocityPath) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  TinyModels& t = *models_;
  const int M = 13, D = t.D(), W = t.generator.config().transformer.width;
  const Tensor zc = make_tensor(ctx(), {M, W}, "zc"), zu = make_tensor(ctx(), {M, W}, "zu"),
               noise = make_tensor(ctx(), {M, D}, "noise");
  upload(ctx(), zc, random_latents(M * W, seed));
  upload(ctx(), zu, random_latents(M * W, seed + 1));
  upload(ctx(), noise, random_latents(M * D, seed + 2));
  for (auto solver : {models::OdeSolver::euler, models::OdeSolver::heun}) {
    const models::FlowSampling s{5, solver, 1.0f};
    const auto both = download(ctx(), t.generator.sample_flow(zc, zu, noise, s));
    const auto cond = download(ctx(), t.generator.sample_flow(zc, Tensor{}, noise, s));
    EXPECT_LT(max_abs_diff(both, cond), 1e-5);
    const models::FlowSampling strong{5, solver, 3.0f};
    EXPECT_GT(max_abs_diff(download(ctx(), t.generator.sample_flow(zc, zu, noise, strong)), cond), 1e-4);
  }
}

TEST_F(GenerateLoop, SameSeedSameMotionOtherSeedOtherMotion) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  TinyModels& t = *models_;
  const std::vector<Request> requests = {{kCaptions[0], 6, {}, {}}, {kCaptions[2], 9, {}, {}}};
  const GenerateOptions o = fast_options(seed);
  const auto a = generate::generate(ctx(), t.models(), requests, o);
  const auto b = generate::generate(ctx(), t.models(), requests, o);
  GenerateOptions other = o;
  other.seed = o.seed + 1;
  const auto c = generate::generate(ctx(), t.models(), requests, other);
  for (size_t i = 0; i < requests.size(); ++i) {
    ASSERT_EQ(a[i].motion.frames, 4 * requests[i].tokens);
    ASSERT_EQ(a[i].motion.joints, 22);
    EXPECT_EQ(a[i].latents, b[i].latents);
    EXPECT_EQ(a[i].motion.xyz, b[i].motion.xyz);
    EXPECT_EQ(a[i].scores.size(), size_t(o.steps));
    EXPECT_GT(max_abs_diff(a[i].latents, c[i].latents), 1e-3);
    for (float v : a[i].motion.xyz) ASSERT_TRUE(std::isfinite(v));
  }
}

TEST_F(GenerateLoop, BadRequestsAreRefused) {
  TinyModels& t = *models_;
  const GenerateOptions o = fast_options(1);
  const int D = t.D();
  EXPECT_THROW(generate::generate(ctx(), t.models(), {{"  ", 4, {}, {}}}, o), Error);
  EXPECT_THROW(generate::generate(ctx(), t.models(), {{kCaptions[0], 0, {}, {}}}, o), Error);
  EXPECT_THROW(generate::generate(ctx(), t.models(), {{kCaptions[0], 50, {}, {}}}, o), Error);
  EXPECT_THROW(generate::generate(ctx(), t.models(), {{kCaptions[0], 4, {}, {1, 1, 0, 0}}}, o), Error);
  EXPECT_THROW(generate::generate(ctx(), t.models(), {{kCaptions[0], 4, std::vector<float>(4 * D), {0, 0, 0, 0}}}, o),
               Error);
  EXPECT_THROW(generate::generate(ctx(), t.models(), {}, o), Error);
  EXPECT_THROW(generate::tokens_for(3), Error);
  EXPECT_THROW(generate::tokens_for(197), Error);
  EXPECT_THROW(generate::tokens_for(std::nan("")), Error);
  EXPECT_EQ(generate::tokens_for(43), 10);
}

// A smooth synthetic motion (metres): a random pose drifting forward with a sway.
data::Motion test_motion(int frames, uint64_t seed) {
  data::Motion m;
  m.frames = frames;
  m.joints = 22;
  const auto pose = random_vec(66, seed, -0.4, 0.4);
  for (int t = 0; t < frames; ++t)
    for (int d = 0; d < 66; ++d)
      m.xyz.push_back(static_cast<float>(pose[d] + (d % 3 == 1 ? 1.0 : 0.0) + (d % 3 == 2 ? 0.03 * t : 0.0) +
                                         0.05 * std::sin(0.3 * t + d)));
  return m;
}

TEST_F(GenerateLoop, EditKeepsGivenTokensAndFramesBitIdentical) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  TinyModels& t = *models_;
  const data::Motion motion = test_motion(42, seed);  // 10 whole tokens and 2 frames past them
  const int L = 10, D = t.D();
  for (auto mode : {generate::EditMode::inpaint, generate::EditMode::outpaint, generate::EditMode::prefix,
                    generate::EditMode::suffix}) {
    const auto edited = generate::edit_tokens(mode, L);
    const auto r = generate::edit_motion(ctx(), t.models(), motion, kCaptions[1], edited, fast_options(seed));
    ASSERT_EQ(r.motion.frames, motion.frames);
    int boundaries = 0;
    for (int l = 0; l < L; ++l) {
      if (l > 0 && edited[l] != edited[l - 1]) ++boundaries;
      for (int c = 0; c < D; ++c)
        if (!edited[l]) ASSERT_EQ(r.latents[size_t(l) * D + c], r.given[size_t(l) * D + c]) << "token " << l;
      for (int i = 4 * l * 66; i < 4 * (l + 1) * 66; ++i)
        if (!edited[l]) ASSERT_EQ(r.motion.xyz[i], motion.xyz[i]) << "token " << l;
    }
    for (size_t i = size_t(4 * L) * 66; i < motion.xyz.size(); ++i) ASSERT_EQ(r.motion.xyz[i], motion.xyz[i]);
    EXPECT_EQ(r.seams.size(), size_t(boundaries + (edited[L - 1] ? 1 : 0)));
    // A seam's speed is the mean over joints of |p[f] - p[f - 1]| at 20 fps.
    for (const auto& seam : r.seams) {
      double sum = 0;
      for (int j = 0; j < 22; ++j) {
        const float *a = r.motion.at(seam.frame, j), *b = r.motion.at(seam.frame - 1, j);
        sum += std::hypot(double(a[0]) - b[0], double(a[1]) - b[1], double(a[2]) - b[2]);
      }
      EXPECT_NEAR(seam.speed, sum / 22 * 20, 1e-5 * (1 + seam.speed)) << "seam at " << seam.frame;
    }
    EXPECT_GT(r.typical_speed, 0.0);
    EXPECT_GT(max_abs_diff(r.latents, r.given), 1e-3);
  }
  // Seconds to tokens: 0.5 s - 1.0 s at 20 fps are frames [10, 20), tokens 2, 3 and 4.
  EXPECT_EQ(generate::edit_tokens_for_ranges("0.5s-1.0s", 20, L), (std::vector<uint8_t>{0, 0, 1, 1, 1, 0, 0, 0, 0, 0}));
  EXPECT_EQ(generate::edit_tokens_for_ranges("0-0.2,1.8s-9s", 20, L), (std::vector<uint8_t>{1, 0, 0, 0, 0, 0, 0, 0, 0, 1}));
  for (const char* bad : {"", "abc", "1.0s-0.5s", "3s-4s", "1s", "1s-x"})
    EXPECT_THROW(generate::edit_tokens_for_ranges(bad, 20, L), Error) << bad;
  EXPECT_THROW(generate::edit_mode_by_name("middle"), Error);
}

// What `coamd edit` and the C API take: a mode or ranges of a motion's whole tokens.
TEST(GenerateEdit, RegionOfAMotionIsItsModeOrRangesOverWholeTokens) {
  const data::Motion motion = test_motion(42, 3);  // 10 whole tokens
  EXPECT_EQ(generate::edit_region(motion, "inpaint", "", 20), generate::edit_tokens(generate::EditMode::inpaint, 10));
  EXPECT_EQ(generate::edit_region(motion, "", "0.5s-1.0s", 20), generate::edit_tokens_for_ranges("0.5s-1.0s", 20, 10));
  expect_error([&] { generate::edit_region(motion, "inpaint", "0s-1s", 20); }, Status::invalid_argument, {"mode or time ranges"});
  expect_error([&] { generate::edit_region(motion, "", "", 20); }, Status::invalid_argument, {"mode or time ranges"});
  expect_error([&] { generate::edit_region(test_motion(3, 3), "inpaint", "", 20); }, Status::invalid_argument, {"3 frames"});
  expect_error([&] { generate::edit_region(test_motion(200, 3), "suffix", "", 20); }, Status::invalid_argument, {"200 frames"});
  EXPECT_EQ(generate::edit_region(test_motion(199, 3), "suffix", "", 20).size(), 49u);
}

// The decoded frames of each edited run are shifted to meet the kept input at its ends. A decoding
// error linear in time (an offset plus a drift, joint by joint) is removed exactly inside a run
// with two kept neighbours, and down to its drift from the one anchor of a run at either end.
TEST(GenerateEdit, DecodedRunsMeetTheKeptFrames) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  data::Motion input = test_motion(42, seed);  // 10 whole tokens and 2 frames past them
  const int L = 10, frames = 40, dims = 66;
  // High enough above the floor that no decoded frame is lifted (DecodedRunsDoNotGoUnderTheInputsFloor).
  for (size_t k = 1; k < input.xyz.size(); k += 3) input.xyz[k] += 2.0f;
  const auto offset = random_vec(dims, seed + 1, -0.5, 0.5), drift = random_vec(dims, seed + 2, -0.02, 0.02);
  data::Motion decoded{frames, 22, {}};
  for (int t = 0; t < frames; ++t)
    for (int i = 0; i < dims; ++i)
      decoded.xyz.push_back(static_cast<float>(input.xyz[size_t(t) * dims + i] + offset[i] + drift[i] * t));
  // Runs: frames [0, 8) (right anchor 8), [16, 28) (anchors 15 and 28), [32, 40) (left anchor 31).
  const std::vector<uint8_t> edited{1, 1, 0, 0, 1, 1, 1, 0, 1, 1};
  data::Motion out = input;
  generate::meet_kept_frames(decoded, edited, out);
  for (int t = 0; t < input.frames; ++t)
    for (int i = 0; i < dims; ++i) {
      const size_t k = size_t(t) * dims + i;
      const int token = t / 4;
      if (token >= L || !edited[token]) {
        ASSERT_EQ(out.xyz[k], input.xyz[k]) << "kept frame " << t;
        continue;
      }
      const int anchor = t < 8 ? 8 : t >= 32 ? 31 : -1;
      const double expected = input.xyz[k] + (anchor < 0 ? 0.0 : drift[i] * (t - anchor));
      ASSERT_NEAR(out.xyz[k], expected, 1e-5) << "frame " << t << " value " << i;
    }
  // Every token edited: the decoded frames as they are.
  data::Motion all = input;
  generate::meet_kept_frames(decoded, std::vector<uint8_t>(L, 1), all);
  for (size_t k = 0; k < decoded.xyz.size(); ++k) ASSERT_EQ(all.xyz[k], decoded.xyz[k]);
  decoded.frames = 36;
  expect_error([&] { generate::meet_kept_frames(decoded, edited, out); }, Status::invalid_argument,
               {"36 decoded frames", "10 tokens"});
}

// A decoded run that sinks under the floor the input stands on is lifted onto it whole: each
// frame's pose keeps its shape (one vertical offset for every joint) and its lowest joint ends on
// the floor; the frames that stay above it are the shifted decoded ones.
TEST(GenerateEdit, DecodedRunsDoNotGoUnderTheInputsFloor) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  data::Motion input = test_motion(40, seed);
  const int dims = 66;
  for (int t = 0; t < input.frames; ++t) {  // onto the floor, frame by frame
    float lowest = input.xyz[size_t(t) * dims + 1];
    for (int j = 0; j < 22; ++j) lowest = std::min(lowest, input.xyz[size_t(t) * dims + 3 * j + 1]);
    for (int j = 0; j < 22; ++j) input.xyz[size_t(t) * dims + 3 * j + 1] -= lowest;
  }
  data::Motion decoded = input;  // equal at the anchors: no shift; sinking in between
  const auto sink = random_vec(40, seed + 1, 0.0, 0.3);
  for (int t = 12; t < 28; ++t)
    for (int j = 0; j < 22; ++j) decoded.xyz[size_t(t) * dims + 3 * j + 1] -= static_cast<float>(sink[t] * (j % 2 ? 1.0 : 0.5));
  const std::vector<uint8_t> edited{0, 0, 0, 1, 1, 1, 1, 0, 0, 0};
  data::Motion out = input;
  generate::meet_kept_frames(decoded, edited, out);
  for (int t = 12; t < 28; ++t) {
    const float* o = &out.xyz[size_t(t) * dims];
    const float* d = &decoded.xyz[size_t(t) * dims];
    double lowest = o[1], lift = o[1] - d[1];
    for (int j = 0; j < 22; ++j) {
      lowest = std::min(lowest, double(o[3 * j + 1]));
      ASSERT_EQ(o[3 * j], d[3 * j]) << "frame " << t << " joint " << j;
      ASSERT_EQ(o[3 * j + 2], d[3 * j + 2]) << "frame " << t << " joint " << j;
      ASSERT_NEAR(o[3 * j + 1] - d[3 * j + 1], lift, 1e-5) << "frame " << t << " joint " << j;
    }
    EXPECT_NEAR(lowest, 0.0, 1e-5) << "frame " << t;
    EXPECT_GT(lift, 0.0) << "frame " << t;
  }
}

// The measures `coamd generate` and `coamd edit` print (eval/kinematics.h) on a rigid translation of
// a random pose that stands on the floor.
TEST(GenerateQuality, RigidMotionHasNoBoneVariationAndSteadySpeed) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed " + std::to_string(seed));
  const data::Motion random = test_motion(30, seed);
  std::vector<float> pose(random.xyz.begin(), random.xyz.begin() + 66);
  float lowest = pose[1];
  for (int d = 1; d < 66; d += 3) lowest = std::min(lowest, pose[d]);
  for (int d = 1; d < 66; d += 3) pose[d] -= lowest;
  data::Motion m = random;
  for (int t = 0; t < m.frames; ++t)
    for (int d = 0; d < 66; ++d) m.xyz[t * 66 + d] = pose[d] + (d % 3 == 0 ? 0.02f * t : 0.0f);
  const auto k = eval::clip_kinematics(m, data::smpl22().fps);
  EXPECT_LT(k.bone_variation, 1e-5);
  ASSERT_EQ(k.mean_joint_speed.size(), 29u);
  for (double v : k.mean_joint_speed) EXPECT_NEAR(v, 0.4, 1e-4);  // 2 cm a frame at 20 fps
  EXPECT_EQ(k.penetrating_frames, 0);
  EXPECT_EQ(k.floating_frames, 0);
  EXPECT_EQ(k.spike_frames, 0);
  // Toes and ankles keep their heights, so each of their 29 steps is low, and slides at 0.4 m/s.
  EXPECT_EQ(k.skate_speeds.size(), 4u * 29);
  EXPECT_NEAR(eval::mean_of(k.skate_speeds), 0.4, 1e-4);
  EXPECT_DOUBLE_EQ(eval::share_above(k.skate_speeds, eval::kSkateSpeed), 1.0);
}

// --- the CLI end to end ---------------------------------------------------------------------------

std::string coamd_binary() { return std::string(COAMD_BINARY_DIR) + "/coamd"; }

int run(const std::string& args) {
  const std::string command = "'" + coamd_binary() + "' " + args + " > /dev/null 2>&1";
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

class GenerateCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new ScratchDir("generate-cli");
    TinyModels t(fresh_seed(), true);
    train::save_autoencoder(ctx(), (dir_->path() / "ae.safetensors").string(), t.ae, t.ae_stats);
    train::save_recognizer(ctx(), (dir_->path() / "mar.safetensors").string(), t.mar, t.mar_stats, {});
    train::GenCheckpoint parts;
    parts.ae = {"ae.safetensors", "", t.generator.config().transformer.channels};
    parts.text_encoder = {"mar.safetensors", "", t.generator.config().transformer.condition};
    train::save_generator(ctx(), (dir_->path() / "gen.safetensors").string(), t.generator, parts);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
    if (!std::filesystem::exists(coamd_binary())) GTEST_SKIP() << "no CLI at " << coamd_binary();
  }
  static std::string path(const std::string& name) { return (dir_->path() / name).string(); }
  static std::string models() {
    return "--ae '" + path("ae.safetensors") + "' --recognizer '" + path("mar.safetensors") + "' --generator '" +
           path("gen.safetensors") + "' --steps 3 --ode-steps 2 --quiet";
  }
  static ScratchDir* dir_;
};
ScratchDir* GenerateCli::dir_ = nullptr;

TEST_F(GenerateCli, GenerateWritesNpyGifBvhAndJson) {
  const std::string args = "generate 'a person walks forward' --frames 42 " + models() + " --seed 3 -o '" +
                           path("walk.npy") + "' --gif '" + path("walk.gif") + "' --bvh '" + path("walk.bvh") +
                           "' --json '" + path("walk.json") + "'";
  ASSERT_EQ(run(args), 0) << args;
  const auto npy = data::read_npy<float>(path("walk.npy"));
  ASSERT_EQ(npy.shape, (std::vector<int64_t>{40, 22, 3}));
  for (float v : npy.data) ASSERT_TRUE(std::isfinite(v));
  const DecodedGif gif = decode_gif(io::read_file(path("walk.gif")));
  ASSERT_TRUE(gif.error.empty()) << gif.error;
  EXPECT_EQ(gif.frames.size(), 40u);
  EXPECT_EQ(gif.width, 480);
  const auto bvh = data::read_bvh(path("walk.bvh"));
  EXPECT_EQ(bvh.frames, 40);
  const auto json = nlohmann::json::parse(io::read_file(path("walk.json")));
  EXPECT_EQ(json.at("frames"), 40);
  EXPECT_EQ(json.at("settings").at("seed"), 3);
  // The same seed writes the same motion.
  ASSERT_EQ(run("generate 'a person walks forward' --frames 42 " + models() + " --seed 3 -o '" + path("again.npy") + "'"), 0);
  EXPECT_EQ(data::read_npy<float>(path("again.npy")).data, npy.data);
  // Two prompts: numbered files.
  ASSERT_EQ(run("generate 'a person jumps up' 'someone waves a hand' --seconds 1 --no-guidance " + models() + " -o '" +
                path("two.npy") + "'"),
            0);
  EXPECT_EQ(data::read_npy<float>(path("two_2.npy")).shape, (std::vector<int64_t>{20, 22, 3}));
}

TEST_F(GenerateCli, EditWritesTheEditedMotion) {
  const data::Motion motion = test_motion(40, 11);
  data::write_npy(path("in.npy"), motion.xyz.data(), {40, 22, 3});
  ASSERT_EQ(run("edit '" + path("in.npy") + "' 'a person jumps up' --regenerate 0.5s-1.0s " + models() + " -o '" +
                path("edited.npy") + "'"),
            0);
  const auto out = data::read_npy<float>(path("edited.npy"));
  ASSERT_EQ(out.shape, (std::vector<int64_t>{40, 22, 3}));
  for (int i = 0; i < 8 * 66; ++i) ASSERT_EQ(out.data[i], motion.xyz[i]);  // tokens 0 and 1 kept
}

TEST_F(GenerateCli, ABundleGeneratesWhatItsCheckpointsDo) {
  const std::string bundle = path("bundle");
  ASSERT_EQ(run("bundle --ae '" + path("ae.safetensors") + "' --recognizer '" + path("mar.safetensors") +
                "' --generator '" + path("gen.safetensors") + "' --out '" + bundle + "' --dtype f32"),
            0);
  for (const char* part : {"ae", "recognizer", "generator"})
    EXPECT_TRUE(std::filesystem::exists(bundle + "/" + part + ".safetensors")) << part;
  // The generator names the bundle's own files as its sources, by digest.
  const train::GenCheckpoint packed = train::read_gen_checkpoint(bundle + "/generator.safetensors");
  EXPECT_EQ(packed.ae.path, "ae.safetensors");
  EXPECT_EQ(packed.ae.digest, train::digest_file(bundle + "/ae.safetensors"));
  EXPECT_EQ(packed.text_encoder.path, "recognizer.safetensors");
  EXPECT_EQ(packed.text_encoder.digest, train::digest_file(bundle + "/recognizer.safetensors"));
  const std::string fast = " --frames 24 --seed 4 -o '";
  const std::string quick = " --steps 3 --ode-steps 2 --quiet" + fast;
  ASSERT_EQ(run("generate 'a person jumps up' " + models() + fast + path("files.npy") + "'"), 0);
  ASSERT_EQ(run("generate 'a person jumps up' --model '" + bundle + "'" + quick + path("bundle.npy") + "'"), 0);
  EXPECT_EQ(data::read_npy<float>(path("bundle.npy")).data, data::read_npy<float>(path("files.npy")).data);
  // A file named beside --model replaces the bundle's; a directory without the three is refused.
  ASSERT_EQ(run("generate 'a person jumps up' --model '" + bundle + "' --generator '" + path("gen.safetensors") + "'" +
                quick + path("mixed.npy") + "'"),
            0);
  EXPECT_NE(run("generate 'a person jumps up' --model '" + path("nothing") + "'" + quick + path("none.npy") + "'"), 0);
  EXPECT_FALSE(std::filesystem::exists(path("none.npy")));
  // A recognizer is not an autoencoder: bundle refuses and writes nothing.
  EXPECT_NE(run("bundle --ae '" + path("mar.safetensors") + "' --recognizer '" + path("mar.safetensors") +
                "' --generator '" + path("gen.safetensors") + "' --out '" + path("bad-bundle") + "'"),
            0);
  EXPECT_FALSE(std::filesystem::exists(path("bad-bundle")));
}

// `coamd bundle --cfg S` makes S the bundle's own CFG scale: generation without --cfg samples with
// it, --cfg still overrides it, re-bundling keeps it, and a bundle naming none samples at 4.5.
TEST_F(GenerateCli, ABundlesCfgScaleIsWhatGenerationUsesUnlessToldOtherwise) {
  const std::string sources = " --ae '" + path("ae.safetensors") + "' --recognizer '" + path("mar.safetensors") +
                              "' --generator '" + path("gen.safetensors") + "' --dtype f32 --out '";
  ASSERT_EQ(run("bundle" + sources + path("cfg2") + "' --cfg 2"), 0);
  ASSERT_EQ(run("bundle" + sources + path("cfg-none") + "'"), 0);
  const std::string in2 = path("cfg2");
  ASSERT_EQ(run("bundle --ae '" + in2 + "/ae.safetensors' --recognizer '" + in2 + "/recognizer.safetensors' --generator '" +
                in2 + "/generator.safetensors' --dtype f32 --out '" + path("cfg2-again") + "'"),
            0);
  const auto motion = [&](const std::string& bundle, const std::string& flags, const std::string& name) {
    const std::string args = "generate 'a person jumps up' --model '" + path(bundle) + "' --frames 24 --seed 5 " +
                             "--steps 3 --ode-steps 2 --quiet " + flags + " -o '" + path(name) + "' --json '" +
                             path(name + ".json") + "'";
    EXPECT_EQ(run(args), 0) << args;
    return data::read_npy<float>(path(name)).data;
  };
  const auto own = motion("cfg2", "", "own.npy");
  EXPECT_EQ(own, motion("cfg-none", "--cfg 2", "told2.npy"));
  EXPECT_EQ(own, motion("cfg2-again", "", "again.npy"));
  EXPECT_EQ(motion("cfg2", "--cfg 4.5", "told45.npy"), motion("cfg-none", "", "paper.npy"));
  EXPECT_NE(own, motion("cfg-none", "", "paper2.npy"));
  EXPECT_EQ(nlohmann::json::parse(io::read_file(path("own.npy.json"))).at("settings").at("cfg"), 2.0);
  EXPECT_EQ(nlohmann::json::parse(io::read_file(path("paper.npy.json"))).at("settings").at("cfg"), 4.5);

  // A malformed scale is refused when loading, naming the file.
  io::Safetensors gen = io::read_safetensors(path("cfg2/generator.safetensors"));
  gen.metadata["sampling"] = "{\"cfg_scale\": \"high\"}";
  std::filesystem::create_directories(path("cfg-bad"));
  for (const char* part : {"ae", "recognizer"})
    std::filesystem::copy_file(path(std::string("cfg2/") + part + ".safetensors"),
                               path(std::string("cfg-bad/") + part + ".safetensors"));
  io::write_safetensors(path("cfg-bad/generator.safetensors"), gen);
  expect_error([&] { generate::load_bundle(ctx(), generate::bundle_in(path("cfg-bad"))); }, Status::format_error,
               {"cfg-bad/generator.safetensors", "sampling"});
}

// An F16 bundle (the default) holds the weights rounded to half precision: half the bytes, and
// every reader turns them back into exactly those rounded float32 values, so it generates what an
// F32 bundle of the rounded weights does, bit for bit, and close to the unrounded one.
TEST_F(GenerateCli, AnF16BundleIsHalfTheSizeAndAgreesWithTheF32One) {
  auto pack = [&](const std::string& from, const std::string& out, const std::string& flags) {
    const bool files = from.empty();
    const std::string ae = files ? path("ae.safetensors") : from + "/ae.safetensors";
    const std::string mar = files ? path("mar.safetensors") : from + "/recognizer.safetensors";
    const std::string gen = files ? path("gen.safetensors") : from + "/generator.safetensors";
    return run("bundle --ae '" + ae + "' --recognizer '" + mar + "' --generator '" + gen + "' --out '" + out + "'" + flags);
  };
  const std::string f32 = path("bundle-f32"), f16 = path("bundle-f16"), widened = path("bundle-f16-as-f32");
  ASSERT_EQ(pack("", f32, " --dtype f32"), 0);
  ASSERT_EQ(pack("", f16, ""), 0);
  ASSERT_EQ(pack(f16, widened, " --dtype f32"), 0);  // a bundle converts like checkpoints
  EXPECT_NE(pack("", path("bundle-bad"), " --dtype f64"), 0);
  EXPECT_FALSE(std::filesystem::exists(path("bundle-bad")));
  for (const char* part : {"ae", "recognizer", "generator"}) {
    const std::string name = std::string("/") + part + ".safetensors";
    const io::Safetensors half = io::read_safetensors(f16 + name), full = io::read_safetensors(f32 + name);
    size_t floats = 0;
    for (const auto& [tensor, t] : half.tensors()) {
      if (t.dtype != DType::f32) continue;
      EXPECT_EQ(t.storage, io::FloatStorage::f16) << part << " " << tensor;
      floats += t.f32.size();
      const std::vector<float>& exact = full.f32(tensor);
      for (size_t i = 0; i < exact.size(); ++i)  // rounded, not just close: within half a half-ulp
        ASSERT_EQ(t.f32[i], io::float_from_f16(io::f16_from_float(exact[i]))) << part << " " << tensor << "[" << i << "]";
    }
    // Two bytes fewer per weight; the header's shorter offsets save a few more.
    const double saved = double(std::filesystem::file_size(f32 + name)) - double(std::filesystem::file_size(f16 + name));
    EXPECT_NEAR(saved, 2.0 * floats, 8.0 * half.tensors().size() + 8) << part;
  }
  const std::string quick = " 'a person walks forward' --frames 24 --steps 3 --ode-steps 2 --quiet --seed ";
  auto generate_from = [&](const std::string& bundle, int seed, const std::string& out) {
    EXPECT_EQ(run("generate --model '" + bundle + "'" + quick + std::to_string(seed) + " -o '" + path(out) + "'"), 0);
    return data::read_npy<float>(path(out)).data;
  };
  float worst = 0;
  for (int seed : {1, 2, 3}) {
    const auto half = generate_from(f16, seed, "f16.npy");
    EXPECT_EQ(generate_from(f16, seed, "f16-again.npy"), half) << "seed " << seed;
    EXPECT_EQ(generate_from(widened, seed, "widened.npy"), half) << "seed " << seed;
    const auto full = generate_from(f32, seed, "f32.npy");
    ASSERT_EQ(full.size(), half.size());
    for (size_t i = 0; i < full.size(); ++i) worst = std::max(worst, std::fabs(full[i] - half[i]));
  }
  // Each weight moves by at most 2^-12 of itself. Seen: up to 5.8e-4 m on these random-weight tiny
  // models (gtest seeds 0 to 9; the default model: 4 to 11 mm, README); 1 cm here would be a real
  // change.
  EXPECT_LT(worst, 0.01f);
  std::printf("f16 vs f32 bundle: max coordinate difference %.3g m over seeds 1-3\n", worst);
  auto embed = [&](const std::string& bundle, const std::string& out) {
    EXPECT_EQ(run("embed text 'a person walks forward' 'a person jumps up' --model '" + bundle + "' --out '" + path(out) + "'"), 0);
    return data::read_npy<float>(path(out)).data;
  };
  const auto text_half = embed(f16, "text-f16.npy"), text_full = embed(f32, "text-f32.npy");
  ASSERT_EQ(text_half.size(), text_full.size());
  float text_worst = 0;
  for (size_t i = 0; i < text_full.size(); ++i) text_worst = std::max(text_worst, std::fabs(text_full[i] - text_half[i]));
  EXPECT_LT(text_worst, 2e-3f);  // unit-length embeddings; seen: up to 1.4e-4
  std::printf("f16 vs f32 bundle: max text-embedding difference %.3g\n", text_worst);

  // A weight a half cannot hold: the f16 bundle is refused naming the checkpoint and the tensor,
  // nothing is written, and f32 still packs it.
  io::Safetensors huge = io::read_safetensors(path("gen.safetensors"));
  std::string tensor;
  const io::Safetensors shipped = train::inference_weights(huge);
  for (const auto& [name, t] : shipped.tensors())
    if (t.dtype == DType::f32 && !t.f32.empty()) tensor = name;
  ASSERT_FALSE(tensor.empty());
  const std::string stored = huge.has(train::kEmaPrefix + tensor) ? train::kEmaPrefix + tensor : tensor;
  std::vector<float> values = huge.f32(stored);
  values.back() = -1e5f;
  huge.put(stored, huge.tensor(stored).shape, values);
  io::write_safetensors(path("gen-huge.safetensors"), huge);
  const generate::BundleFiles sources{path("ae.safetensors"), path("mar.safetensors"), path("gen-huge.safetensors")};
  expect_error([&] { generate::pack_bundle(sources, path("bundle-huge"), io::FloatStorage::f16); },
               Status::numeric_error, {"gen-huge.safetensors", "'" + tensor + "'", "65504"});
  EXPECT_FALSE(std::filesystem::exists(path("bundle-huge")));
  EXPECT_EQ(generate::pack_bundle(sources, path("bundle-huge"), io::FloatStorage::f32).size(), 3u);
}

// The lengths `coamd generate` and the C API give each prompt: frames as whole tokens, or for 0
// the length predictor's draw, here a generator without one: kDefaultSeconds.
TEST_F(GenerateCli, TextRequestsTakeTheirLengthsOrTheDefault) {
  const auto loaded =
      generate::load_bundle(ctx(), {path("ae.safetensors"), path("mar.safetensors"), path("gen.safetensors")});
  ASSERT_EQ(loaded.length_predictor, nullptr);
  const auto r = generate::text_requests(ctx(), loaded, {kCaptions[0], kCaptions[1]}, {43, 0}, 1);
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].text, kCaptions[0]);
  EXPECT_EQ(r[0].tokens, 10);
  EXPECT_EQ(r[1].tokens, int(generate::kDefaultSeconds * 20 / 4));
  expect_error([&] { generate::text_requests(ctx(), loaded, {kCaptions[0], " "}, {40, 40}, 1); },
               Status::invalid_argument, {"prompt 2 is empty"});
  expect_error([&] { generate::text_requests(ctx(), loaded, {kCaptions[0]}, {40, 40}, 1); },
               Status::invalid_argument, {"2 lengths for 1 prompts"});
  expect_error([&] { generate::text_requests(ctx(), loaded, {kCaptions[0]}, {3}, 1); }, Status::invalid_argument,
               {"4 to 196 frames, got 3"});
}

// What a command printed on stdout, and its exit status.
std::pair<int, std::string> run_capturing(const std::string& args) {
  const std::string command = "'" + coamd_binary() + "' " + args + " 2>/dev/null";
  FILE* pipe = popen(command.c_str(), "r");
  std::string out;
  char buffer[4096];
  for (size_t n; (n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0;) out.append(buffer, n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

// The sampling defaults are the documented ones (README, coamd.h, the Python docstring: K 12, Heun
// 16, the model's own CFG scale (4.5 for a bundle naming none), guidance on, gamma 1), and the
// CLI's --ode of generate, edit and eval generation shows the library's solver.
TEST(GenerateDefaults, LibraryAndCliDefaultsAreTheDocumentedOnes) {
  const generate::GenerateOptions d;
  EXPECT_EQ(d.steps, 12);
  EXPECT_EQ(d.flow.solver, models::OdeSolver::heun);
  EXPECT_EQ(d.flow.steps, 16);
  EXPECT_TRUE(std::isnan(d.flow.guidance_scale));
  EXPECT_EQ(generate::kPaperCfgScale, 4.5f);
  EXPECT_TRUE(d.guidance);
  EXPECT_EQ(d.gamma, 1.0f);
  EXPECT_FALSE(d.guidance_at_end);
  if (!std::filesystem::exists(coamd_binary())) GTEST_SKIP() << "no CLI at " << coamd_binary();
  for (const char* command : {"generate", "edit", "eval generation"}) {
    const auto [status, help] = run_capturing(std::string(command) + " --help");
    EXPECT_EQ(status, 0) << command;
    EXPECT_NE(help.find("--ode TEXT=heun"), std::string::npos) << command << ":\n" << help;
    EXPECT_NE(help.find("--ode-steps INT=16"), std::string::npos) << command << ":\n" << help;
  }
}

// The score column of `coamd recognize` / `retrieve` lines ("  0.1234  name").
std::vector<double> scores_of(const std::string& out) {
  std::vector<double> scores;
  std::istringstream lines(out);
  for (std::string line; std::getline(lines, line);) scores.push_back(std::stod(line));
  return scores;
}

// recognize, retrieve (both ways) and embed on the tiny recognizer: results best first, as many as
// asked, with the embeddings' scores; a bad query is an error.
TEST_F(GenerateCli, RecognizeRetrieveAndEmbedUseTheRecognizer) {
  const std::string mar = " --ckpt '" + path("mar.safetensors") + "'";
  const std::string data = test::write_test_synth(path("retrieval"), 12, 3);
  const data::Motion motion = test_motion(40, 5);
  data::write_npy(path("query.npy"), motion.xyz.data(), {motion.frames, 22, 3});

  auto [status, out] = run_capturing("retrieve --text 'a person walks forward' --data '" + data + "' --split all --top 3" + mar);
  ASSERT_EQ(status, 0) << out;
  auto scores = scores_of(out);
  ASSERT_EQ(scores.size(), 3u) << out;
  EXPECT_TRUE(std::is_sorted(scores.rbegin(), scores.rend())) << out;
  std::tie(status, out) = run_capturing("retrieve --motion '" + path("query.npy") + "' --data '" + data + "' --split all --top 2" + mar);
  ASSERT_EQ(status, 0) << out;
  EXPECT_EQ(scores_of(out).size(), 2u) << out;
  std::tie(status, out) = run_capturing("recognize '" + path("query.npy") + "' --labels 'walk forward,jump up,wave' --top 5" + mar);
  ASSERT_EQ(status, 0) << out;
  scores = scores_of(out);
  ASSERT_EQ(scores.size(), 3u) << out;

  // The recognition scores are the cosines of the embeddings that `embed` writes.
  ASSERT_EQ(run("embed motion '" + path("query.npy") + "' --out '" + path("motion_e.npy") + "'" + mar), 0);
  ASSERT_EQ(run("embed text 'walk forward' 'jump up' 'wave' --out '" + path("text_e.npy") + "'" + mar), 0);
  const auto m = data::read_npy<float>(path("motion_e.npy")), t = data::read_npy<float>(path("text_e.npy"));
  ASSERT_EQ(t.shape.size(), 2u);
  ASSERT_EQ(t.shape[0], 3);
  const int E = static_cast<int>(t.shape[1]);
  std::vector<double> cosines;
  for (int i = 0; i < 3; ++i) {
    double c = 0;
    for (int d = 0; d < E; ++d) c += double(m.data[d]) * t.data[size_t(i) * E + d];
    cosines.push_back(c);
  }
  std::sort(cosines.rbegin(), cosines.rend());
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(scores[i], cosines[i], 1e-3) << out;

  EXPECT_NE(run("retrieve --data '" + data + "'" + mar), 0);
  EXPECT_NE(run("retrieve --text '' --data '" + data + "' --split all" + mar), 0);
}

TEST_F(GenerateCli, BadInputWritesNothing) {
  const std::string out = path("bad.npy");
  EXPECT_NE(run("generate '  ' --frames 40 " + models() + " -o '" + out + "'"), 0);
  EXPECT_NE(run("generate 'a person jumps up' --frames 400 " + models() + " -o '" + out + "'"), 0);
  EXPECT_NE(run("generate 'a person jumps up' --frames 2 " + models() + " -o '" + out + "'"), 0);
  EXPECT_NE(run("generate 'a person jumps up' --frames 40 --ae '" + path("missing.safetensors") +
                "' --recognizer '" + path("mar.safetensors") + "' --generator '" + path("gen.safetensors") + "' -o '" +
                out + "'"),
            0);
  EXPECT_NE(run("generate 'a person jumps up' --frames 40 --ae '" + path("gen.safetensors") + "' --recognizer '" +
                path("mar.safetensors") + "' --generator '" + path("gen.safetensors") + "' -o '" + out + "'"),
            0);
  EXPECT_NE(run("generate 'a person jumps up' --frames 40 " + models() + " --ode rk4 -o '" + out + "'"), 0);
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace coamd::test
