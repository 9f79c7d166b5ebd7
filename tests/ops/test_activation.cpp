#include "ops/activation.h"

#include "op_test.h"
#include "ref/activation.h"

namespace coamd::test {
namespace {

using ops::Activation;

class ActivationTest : public ::testing::TestWithParam<Activation> {};

// Inputs away from ReLU's kink so finite differences see a smooth function.
ref::Vec inputs_away_from_zero(int64_t n, uint64_t seed) {
  ref::Vec x = random_vec(n, seed, -3.0, 3.0);
  for (int64_t i = 0; i < n; ++i)
    if (std::abs(x[i]) < 1e-3) x[i] = 0.5;
  return x;
}

TEST_P(ActivationTest, ForwardMatchesReference) {
  const Activation a = GetParam();
  for (int n : {1, 15, 16, 17, 63, 64, 65, 1000, 4097}) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(std::string(ops::activation_name(a)) + " n=" + std::to_string(n) +
                 " seed=" + std::to_string(seed));
    const ref::Vec x = inputs_away_from_zero(n, seed);
    Guarded in({n}, "in"), out({n}, "out");
    in.set(x);
    ops::activation_forward(ctx(), a, out, in, 0.2f);
    expect_nmse(out.get(), ref::activation_forward(a, x, 0.2), 1e-12, "forward");
  }
}

TEST_P(ActivationTest, BackwardMatchesReference) {
  const Activation a = GetParam();
  for (int n : {1, 15, 16, 17, 63, 64, 65, 1000}) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(std::string(ops::activation_name(a)) + " n=" + std::to_string(n) +
                 " seed=" + std::to_string(seed));
    const ref::Vec x = inputs_away_from_zero(n, seed);
    const ref::Vec g = random_vec(n, seed + 1);
    Guarded in({n}, "in"), d_out({n}, "d_out"), d_in({n}, "d_in");
    in.set(x);
    d_out.set(g);
    ops::activation_backward(ctx(), a, d_in, d_out, in, 0.2f);
    // d_in = g f'(x) with f' rounded to float: the error is absolute in f', so it is measured
    // against the incoming gradient's scale. f' crosses zero (GELU near -0.75, SiLU near -1.28),
    // where the error relative to d_in itself would judge the rounding of one tiny element.
    const ref::Vec got = d_in.get(), want = ref::activation_backward(a, g, x, 0.2);
    ASSERT_TRUE(got.allFinite()) << "backward wrote a non-finite element";
    EXPECT_LE((got - want).squaredNorm() / g.squaredNorm(), 1e-12) << "backward";
  }
}

TEST_P(ActivationTest, ReferenceBackwardMatchesFiniteDifferences) {
  const Activation a = GetParam();
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Vec x = inputs_away_from_zero(65, seed);
  const ref::Vec g = random_vec(65, seed + 1);
  auto loss = [&](const ref::Vec& v) { return ref::activation_forward(a, v, 0.2).dot(g); };
  expect_gradient(loss, x, ref::activation_backward(a, g, x, 0.2), 1e-6, "activation");
}

TEST(ActivationTest, SizeMismatchIsAClearError) {
  Guarded in({16}, "in"), out({17}, "out");
  try {
    ops::activation_forward(ctx(), Activation::relu, out, in);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("'out'"), std::string::npos) << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(All, ActivationTest,
                         ::testing::Values(Activation::relu, Activation::leaky_relu,
                                           Activation::gelu, Activation::silu),
                         [](const auto& info) { return std::string(ops::activation_name(info.param)); });

}  // namespace
}  // namespace coamd::test
