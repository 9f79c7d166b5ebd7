// train/checkpoint's inference copy: what a model bundle ships of a training checkpoint.
#include <gtest/gtest.h>

#include "expect_error.h"
#include "io/safetensors.h"
#include "../models/model_test.h"
#include "op_test.h"
#include "train/checkpoint.h"

namespace coamd::test {
namespace {

std::vector<float> values(int n, uint64_t seed) { return to_floats(random_vec(n, seed, -1.0, 1.0)); }

TEST(Checkpoint, InferenceWeightsKeepTheEmaUnderPlainNamesAndDropTheOptimizer) {
  const uint64_t seed = fresh_seed();
  io::Safetensors f;
  f.metadata = {{"format", "coamd-test-1"}, {"config", "{}"}, {"train.rng", "123 456"}, {"train.step", "7"}};
  f.put("w", {2, 3}, values(6, seed));
  f.put("ema.w", {2, 3}, values(6, seed + 1));
  f.put("b", {3}, values(3, seed + 2));  // no EMA: kept as it is
  f.put("length.v", {4}, values(4, seed + 3));
  f.put("ema.length.v", {4}, values(4, seed + 4));
  f.put("optim.m", {13}, values(13, seed + 5));
  f.put("optim.v", {13}, values(13, seed + 6));
  f.put("length.optim.m", {4}, values(4, seed + 7));
  f.put_i32("table", {2}, {5, -9});

  const io::Safetensors out = train::inference_weights(f);
  std::vector<std::string> names;
  for (const auto& [name, t] : out.tensors()) names.push_back(name);
  EXPECT_EQ(names, (std::vector<std::string>{"b", "length.v", "table", "w"}));
  EXPECT_EQ(out.f32("w", {2, 3}), f.f32("ema.w"));
  EXPECT_EQ(out.f32("b", {3}), f.f32("b"));
  EXPECT_EQ(out.f32("length.v", {4}), f.f32("ema.length.v"));
  EXPECT_EQ(out.i32("table", {2}), f.i32("table"));
  EXPECT_FALSE(train::has_ema(out));
  EXPECT_EQ(out.metadata.count("train.rng"), 0u);
  EXPECT_EQ(out.meta("format"), "coamd-test-1");
  EXPECT_EQ(out.meta("train.step"), "7");
  // What is written reads back as the same checkpoint format.
  const io::Safetensors back = train::check_checkpoint(io::Safetensors::parse(out.serialize(), "copy"), "coamd-test-1",
                                                       "a test checkpoint");
  EXPECT_EQ(back.f32("w"), out.f32("w"));
  expect_error([&] { train::check_checkpoint(back, "coamd-ae-1", "an autoencoder checkpoint"); }, Status::format_error,
               {"copy", "not an autoencoder checkpoint"});
}

}  // namespace
}  // namespace coamd::test
