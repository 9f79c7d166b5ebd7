#include "op_test.h"
#include "ops/layernorm.h"
#include "ref/layernorm.h"

namespace coamd::test {
namespace {

// Which affine parameters a case has.
struct Affine {
  bool weight, bias;
};
const Affine kAffines[] = {{false, false}, {true, true}, {true, false}};

std::string describe(int rows, int C, Affine a, uint64_t seed) {
  return "rows=" + std::to_string(rows) + " C=" + std::to_string(C) +
         " weight=" + std::to_string(a.weight) + " bias=" + std::to_string(a.bias) +
         " seed=" + std::to_string(seed);
}

// Inputs with a common offset, so a one-pass variance would lose digits.
ref::Mat inputs(int rows, int C, uint64_t seed) { return random_mat(rows, C, seed, 2.0, 4.0); }

TEST(Layernorm, ForwardMatchesReference) {
  for (int C : {1, 15, 16, 17, 63, 64, 65, 513})
    for (int rows : {1, 17, 64})
      for (Affine a : kAffines) {
        const uint64_t seed = fresh_seed();
        SCOPED_TRACE(describe(rows, C, a, seed));
        const ref::Mat x = inputs(rows, C, seed);
        const ref::Vec w = a.weight ? random_vec(C, seed + 1) : ref::Vec();
        const ref::Vec b = a.bias ? random_vec(C, seed + 2) : ref::Vec();
        Guarded in({rows, C}, "in"), out({rows, C}, "out"), mean({rows}, "mean"),
            rstd({rows}, "rstd"), weight({C}, "weight"), bias({C}, "bias");
        in.set(x);
        weight.set(w.size() ? w : ref::Vec::Zero(C));
        bias.set(b.size() ? b : ref::Vec::Zero(C));
        ops::layernorm_forward(ctx(), out, mean, rstd, in, a.weight ? weight.tensor() : Tensor(),
                               a.bias ? bias.tensor() : Tensor(), 1e-6f);
        const auto want = ref::layernorm_forward(x, w, b, 1e-6);
        expect_nmse(out.get_mat(rows, C), want.out, 1e-11, "out");
        expect_nmse(mean.get(), want.mean, 1e-13, "mean");
        expect_nmse(rstd.get(), want.rstd, 1e-11, "rstd");
      }
}

TEST(Layernorm, BackwardMatchesReferenceAndAccumulatesParameterGradients) {
  for (int C : {1, 15, 16, 17, 64, 65, 513})
    for (int rows : {1, 17, 130})
      for (Affine a : kAffines) {
        const uint64_t seed = fresh_seed();
        SCOPED_TRACE(describe(rows, C, a, seed));
        const ref::Mat x = inputs(rows, C, seed);
        const ref::Vec w = a.weight ? random_vec(C, seed + 1) : ref::Vec();
        // One-signed, so the column sums of d_bias cannot cancel to nearly nothing.
        const ref::Mat g = random_mat(rows, C, seed + 2, 0.1, 1.0);
        const ref::Vec dw0 = random_vec(C, seed + 3), db0 = random_vec(C, seed + 4);
        const auto fwd = ref::layernorm_forward(x, w, ref::Vec(), 1e-6);
        Guarded in({rows, C}, "in"), d_out({rows, C}, "d_out"), d_in({rows, C}, "d_in"),
            mean({rows}, "mean"), rstd({rows}, "rstd"), weight({C}, "weight"),
            d_weight({C}, "d_weight"), d_bias({C}, "d_bias");
        in.set(x);
        d_out.set(g);
        mean.set(fwd.mean);
        rstd.set(fwd.rstd);
        weight.set(w.size() ? w : ref::Vec::Zero(C));
        d_weight.set(dw0);
        d_bias.set(db0);
        ops::layernorm_backward(ctx(), d_in, a.weight ? d_weight.tensor() : Tensor(),
                                a.bias ? d_bias.tensor() : Tensor(), d_out, in, mean, rstd,
                                a.weight ? weight.tensor() : Tensor());
        const auto want = ref::layernorm_backward(g, x, fwd.mean, fwd.rstd, w);
        expect_nmse(d_in.get_mat(rows, C), want.d_in, 1e-9, "d_in");
        // Skipped parameter gradients stay untouched.
        expect_nmse(d_weight.get(), a.weight ? ref::Vec(dw0 + want.d_weight) : dw0, 1e-10,
                    "d_weight");
        expect_nmse(d_bias.get(), a.bias ? ref::Vec(db0 + want.d_bias) : db0, 1e-10, "d_bias");
      }
}

TEST(Layernorm, ReferenceBackwardMatchesFiniteDifferences) {
  const int rows = 3, C = 7;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat x = random_mat(rows, C, seed), g = random_mat(rows, C, seed + 1);
  const ref::Vec w = random_vec(C, seed + 2), b = random_vec(C, seed + 3);
  const auto fwd = ref::layernorm_forward(x, w, b, 1e-5);
  const auto grads = ref::layernorm_backward(g, x, fwd.mean, fwd.rstd, w);
  auto loss = [&](const ref::Mat& xi, const ref::Vec& wi, const ref::Vec& bi) {
    return flat(ref::layernorm_forward(xi, wi, bi, 1e-5).out).dot(flat(g));
  };
  expect_gradient([&](const ref::Vec& v) { return loss(as_mat(v, rows, C), w, b); }, flat(x),
                  flat(grads.d_in), 1e-6, "d_in");
  expect_gradient([&](const ref::Vec& v) { return loss(x, v, b); }, w, grads.d_weight, 1e-6,
                  "d_weight");
  expect_gradient([&](const ref::Vec& v) { return loss(x, w, v); }, b, grads.d_bias, 1e-6,
                  "d_bias");
}

TEST(Layernorm, WrongShapesAreClearErrors) {
  Guarded in({4, 8}, "in"), out({4, 8}, "out"), mean({3}, "mean"), rstd({4}, "rstd"),
      weight({7}, "weight");
  try {
    ops::layernorm_forward(ctx(), out, mean, rstd, in, Tensor(), Tensor(), 1e-6f);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("'mean'"), std::string::npos) << e.what();
  }
  Guarded mean4({4}, "mean4");
  EXPECT_THROW(ops::layernorm_forward(ctx(), out, mean4, rstd, in, weight, Tensor(), 1e-6f), Error);
}

}  // namespace
}  // namespace coamd::test
