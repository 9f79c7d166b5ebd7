#include "conditioning.h"
#include "op_test.h"
#include "ops/layernorm.h"
#include "ref/layernorm.h"
#include "ref/modulate.h"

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

// adaLN conditioning for the modulated LN: shift and scale as chunks 0 and 1 of three (chunk 2
// must stay untouched), read in place (stride 3C) or as dense [B, C] tensors.
ops::Modulation modulation(const Conditioning& cond) {
  return {cond.chunk(0), cond.chunk(1), cond.stride()};
}

struct ModCase {
  int B, L, C;
  bool fused;
};

std::vector<ModCase> mod_cases() {
  std::vector<ModCase> out;
  const std::pair<int, int> samples_tokens[] = {{1, 1}, {3, 17}, {2, 64}};
  for (int C : {1, 15, 16, 17, 63, 64, 65, 513})
    for (auto [B, L] : samples_tokens)
      for (bool fused : {false, true}) out.push_back({B, L, C, fused});
  return out;
}

std::string describe(const ModCase& c, uint64_t seed) {
  return "B=" + std::to_string(c.B) + " L=" + std::to_string(c.L) + " C=" + std::to_string(c.C) +
         " fused=" + std::to_string(c.fused) + " seed=" + std::to_string(seed);
}

// The composed double reference: modulate(LN(x)).
ref::Mat modulated_reference(const ref::Mat& x, const ref::Mat& shift, const ref::Mat& scale,
                             double eps) {
  return ref::modulate_forward(ref::layernorm_forward(x, ref::Vec(), ref::Vec(), eps).out, shift,
                               scale);
}

TEST(Layernorm, ModulatedForwardMatchesReference) {
  for (const ModCase& c : mod_cases()) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(describe(c, seed));
    const int rows = c.B * c.L;
    const ref::Mat x = inputs(rows, c.C, seed);
    const ref::Mat shift = random_mat(c.B, c.C, seed + 1), scale = random_mat(c.B, c.C, seed + 2);
    Conditioning cond(c.B, c.C, 3, c.fused);
    cond.set({shift, scale});
    Guarded in({c.B, c.L, c.C}, "in"), out({c.B, c.L, c.C}, "out"), mean({rows}, "mean"),
        rstd({rows}, "rstd");
    in.set(x);
    ops::layernorm_forward(ctx(), out, mean, rstd, in, modulation(cond), 1e-6f);
    const auto want = ref::layernorm_forward(x, ref::Vec(), ref::Vec(), 1e-6);
    expect_nmse(out.get_mat(rows, c.C), modulated_reference(x, shift, scale, 1e-6), 1e-11, "out");
    expect_nmse(mean.get(), want.mean, 1e-13, "mean");
    expect_nmse(rstd.get(), want.rstd, 1e-11, "rstd");
  }
}

// How the modulated backward receives the skip connection's gradient: not at all, as a separate
// tensor, or already in d_in (aliased).
enum class Skip { none, separate, in_place };

TEST(Layernorm, ModulatedBackwardMatchesReference) {
  for (const ModCase& c : mod_cases())
    for (Skip skip : {Skip::none, Skip::separate, Skip::in_place}) {
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE(describe(c, seed) + " skip=" + std::to_string(int(skip)));
      const int rows = c.B * c.L;
      const ref::Mat x = inputs(rows, c.C, seed);
      // One-signed, so the token sums of d_shift cannot cancel to nearly nothing.
      const ref::Mat g = random_mat(rows, c.C, seed + 1, 0.1, 1.0);
      const ref::Mat scale = random_mat(c.B, c.C, seed + 2);
      const auto fwd = ref::layernorm_forward(x, ref::Vec(), ref::Vec(), 1e-6);
      const auto m = ref::modulate_backward(g, fwd.out, scale);
      const auto want = ref::layernorm_backward(m.d_x, x, fwd.mean, fwd.rstd, ref::Vec());
      Conditioning cond(c.B, c.C, 3, c.fused), d_cond(c.B, c.C, 3, c.fused);
      cond.set({random_mat(c.B, c.C, seed + 3), scale});
      const ref::Mat d_skip = random_mat(rows, c.C, seed + 4);
      Guarded in({c.B, c.L, c.C}, "in"), d_out({c.B, c.L, c.C}, "d_out"),
          d_in({c.B, c.L, c.C}, "d_in"), d_skip_dev({c.B, c.L, c.C}, "d_skip"),
          mean({rows}, "mean"), rstd({rows}, "rstd");
      in.set(x);
      d_out.set(g);
      mean.set(fwd.mean);
      rstd.set(fwd.rstd);
      d_skip_dev.set(d_skip);
      if (skip == Skip::in_place) d_in.set(d_skip);
      const Tensor skip_tensor = skip == Skip::none       ? Tensor()
                                 : skip == Skip::separate ? d_skip_dev.tensor()
                                                          : d_in.tensor();
      ops::layernorm_backward(ctx(), d_in, modulation(d_cond), d_out, in, mean, rstd,
                              modulation(cond), skip_tensor);
      expect_nmse(d_in.get_mat(rows, c.C),
                  skip == Skip::none ? want.d_in : ref::Mat(want.d_in + d_skip), 1e-9, "d_in");
      expect_nmse(d_cond.get(0), m.d_shift, 1e-10, "d_shift");
      expect_nmse(d_cond.get(1), m.d_scale, 1e-10, "d_scale");
      if (c.fused) {
        const ref::Mat third = d_cond.get(2);
        EXPECT_TRUE(third.array().isNaN().all()) << "the third chunk was written";
      }
    }
}

TEST(Layernorm, ModulatedReferenceMatchesFiniteDifferences) {
  const int B = 2, L = 3, C = 5;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat x = random_mat(B * L, C, seed), g = random_mat(B * L, C, seed + 1);
  const ref::Mat shift = random_mat(B, C, seed + 2), scale = random_mat(B, C, seed + 3);
  const auto fwd = ref::layernorm_forward(x, ref::Vec(), ref::Vec(), 1e-5);
  const auto m = ref::modulate_backward(g, fwd.out, scale);
  const auto l = ref::layernorm_backward(m.d_x, x, fwd.mean, fwd.rstd, ref::Vec());
  auto loss = [&](const ref::Mat& xi, const ref::Mat& sh, const ref::Mat& sc) {
    return flat(modulated_reference(xi, sh, sc, 1e-5)).dot(flat(g));
  };
  expect_gradient([&](const ref::Vec& v) { return loss(as_mat(v, B * L, C), shift, scale); },
                  flat(x), flat(l.d_in), 1e-6, "d_in");
  expect_gradient([&](const ref::Vec& v) { return loss(x, as_mat(v, B, C), scale); }, flat(shift),
                  flat(m.d_shift), 1e-6, "d_shift");
  expect_gradient([&](const ref::Vec& v) { return loss(x, shift, as_mat(v, B, C)); }, flat(scale),
                  flat(m.d_scale), 1e-6, "d_scale");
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
  // Modulation rows must divide the input rows (4 rows, 3 samples) and be C wide.
  Guarded cond3({3, 8}, "cond3"), cond_narrow({2, 7}, "narrow"), cond2({2, 8}, "cond2");
  try {
    ops::layernorm_forward(ctx(), out, mean4, rstd, in, {cond3.tensor(), cond3.tensor()}, 1e-6f);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("'cond3'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ops::layernorm_forward(ctx(), out, mean4, rstd, in,
                                      {cond2.tensor(), cond_narrow.tensor()}, 1e-6f),
               Error);
  EXPECT_THROW(
      ops::layernorm_forward(ctx(), out, mean4, rstd, in, {cond2.tensor(), Tensor()}, 1e-6f),
      Error);
}

}  // namespace
}  // namespace coamd::test
