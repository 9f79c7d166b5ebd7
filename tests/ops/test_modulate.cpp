#include <cmath>

#include "conditioning.h"
#include "op_test.h"
#include "ops/modulate.h"
#include "ref/modulate.h"

namespace coamd::test {
namespace {

struct Case {
  int B, L, C;
  bool fused;
};

std::vector<Case> cases() {
  std::vector<Case> out;
  for (int B : {1, 3})
    for (int L : {1, 15, 17})
      for (int C : {1, 16, 65, 300})
        for (bool fused : {false, true}) out.push_back({B, L, C, fused});
  return out;
}

std::string describe(const Case& c, uint64_t seed) {
  return "B=" + std::to_string(c.B) + " L=" + std::to_string(c.L) + " C=" + std::to_string(c.C) +
         " fused=" + std::to_string(c.fused) + " seed=" + std::to_string(seed);
}

bool all_nan(const ref::Mat& m) {
  return m.unaryExpr([](double v) { return std::isnan(v) ? 0.0 : 1.0; }).sum() == 0;
}

TEST(Modulate, ForwardMatchesReference) {
  for (const Case& c : cases()) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(describe(c, seed));
    const int64_t rows = int64_t{c.B} * c.L;
    // One-signed, so x * (1 + scale) + shift cannot cancel to a few ulps (a one-element NMSE is
    // then the relative error of that element, unbounded under cancellation).
    const ref::Mat x = random_mat(rows, c.C, seed, 0.1, 1.0);
    const ref::Mat shift = random_mat(c.B, c.C, seed + 1, 0.1, 1.0);
    const ref::Mat scale = random_mat(c.B, c.C, seed + 2, 0.1, 1.0);
    Conditioning cond(c.B, c.C, 3, c.fused);
    cond.set({shift, scale, random_mat(c.B, c.C, seed + 3)});
    Guarded in({c.B, c.L, c.C}, "x"), out({c.B, c.L, c.C}, "out");
    in.set(x);
    ops::modulate_forward(ctx(), out, in, cond.chunk(0), cond.chunk(1), cond.stride());
    expect_nmse(out.get_mat(rows, c.C), ref::modulate_forward(x, shift, scale), 1e-13, "out");
  }
}

TEST(Modulate, BackwardMatchesReferenceAndLeavesOtherChunksAlone) {
  for (const Case& c : cases()) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(describe(c, seed));
    const int64_t rows = int64_t{c.B} * c.L;
    // One-signed, so the sums over tokens cannot cancel to nearly nothing.
    const ref::Mat x = random_mat(rows, c.C, seed, 0.1, 1.0);
    const ref::Mat g = random_mat(rows, c.C, seed + 1, 0.1, 1.0);
    const ref::Mat scale = random_mat(c.B, c.C, seed + 2);
    Conditioning cond(c.B, c.C, 3, c.fused), d_cond(c.B, c.C, 3, c.fused);
    cond.set({random_mat(c.B, c.C, seed + 3), scale, random_mat(c.B, c.C, seed + 4)});
    Guarded in({c.B, c.L, c.C}, "x"), d_out({c.B, c.L, c.C}, "d_out"), d_x({c.B, c.L, c.C}, "d_x");
    in.set(x);
    d_out.set(g);
    ops::modulate_backward(ctx(), d_x, d_cond.chunk(0), d_cond.chunk(1), d_out, in, cond.chunk(1),
                           cond.stride());
    const auto want = ref::modulate_backward(g, x, scale);
    expect_nmse(d_x.get_mat(rows, c.C), want.d_x, 1e-13, "d_x");
    expect_nmse(d_cond.get(0), want.d_shift, 1e-10, "d_shift");
    expect_nmse(d_cond.get(1), want.d_scale, 1e-10, "d_scale");
    EXPECT_TRUE(all_nan(d_cond.get(2))) << "the third chunk was written";
  }
}

// In place (the residual stream updated) and out of place (the residual left as it was).
TEST(GateResidual, ForwardMatchesReferenceInPlaceAndOutOfPlace) {
  for (const bool in_place : {true, false}) {
    for (const Case& c : cases()) {
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE(describe(c, seed) + (in_place ? " in place" : " out of place"));
      const int64_t rows = int64_t{c.B} * c.L;
      // One-signed, so residual + gate * x cannot cancel (see Modulate.ForwardMatchesReference).
      const ref::Mat r0 = random_mat(rows, c.C, seed, 0.1, 1.0);
      const ref::Mat x = random_mat(rows, c.C, seed + 1, 0.1, 1.0);
      const ref::Mat gate = random_mat(c.B, c.C, seed + 2, 0.1, 1.0);
      Conditioning cond(c.B, c.C, 3, c.fused);
      cond.set({random_mat(c.B, c.C, seed + 3), random_mat(c.B, c.C, seed + 4), gate});
      Guarded residual({c.B, c.L, c.C}, "residual"), in({c.B, c.L, c.C}, "x"),
          out({c.B, c.L, c.C}, "out");
      residual.set(r0);
      in.set(x);
      const ref::Mat want = ref::gate_residual_forward(r0, x, gate);
      if (in_place) {
        ops::gate_residual_forward(ctx(), residual, in, cond.chunk(2), cond.stride());
        expect_nmse(residual.get_mat(rows, c.C), want, 1e-13, "residual");
      } else {
        ops::gate_residual_forward(ctx(), out, residual, in, cond.chunk(2), cond.stride());
        expect_nmse(out.get_mat(rows, c.C), want, 1e-13, "out");
        expect_nmse(residual.get_mat(rows, c.C), r0, 0.0, "residual is unchanged");
      }
    }
  }
}

TEST(GateResidual, BackwardMatchesReference) {
  for (const Case& c : cases()) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(describe(c, seed));
    const int64_t rows = int64_t{c.B} * c.L;
    const ref::Mat x = random_mat(rows, c.C, seed, 0.1, 1.0);
    const ref::Mat g = random_mat(rows, c.C, seed + 1, 0.1, 1.0);
    const ref::Mat gate = random_mat(c.B, c.C, seed + 2);
    Conditioning cond(c.B, c.C, 3, c.fused), d_cond(c.B, c.C, 3, c.fused);
    cond.set({random_mat(c.B, c.C, seed + 3), random_mat(c.B, c.C, seed + 4), gate});
    Guarded in({c.B, c.L, c.C}, "x"), d_res({c.B, c.L, c.C}, "d_residual"),
        d_x({c.B, c.L, c.C}, "d_x");
    in.set(x);
    d_res.set(g);
    ops::gate_residual_backward(ctx(), d_x, d_cond.chunk(2), d_res, in, cond.chunk(2),
                                cond.stride());
    const auto want = ref::gate_residual_backward(g, x, gate);
    expect_nmse(d_x.get_mat(rows, c.C), want.d_x, 1e-13, "d_x");
    expect_nmse(d_cond.get(2), want.d_gate, 1e-10, "d_gate");
    expect_nmse(d_res.get_mat(rows, c.C), g, 0.0, "d_residual is unchanged");
    EXPECT_TRUE(all_nan(d_cond.get(0))) << "the first chunk was written";
  }
}

TEST(Modulate, ReferenceBackwardsMatchFiniteDifferences) {
  const int B = 2, L = 3, C = 4;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat x = random_mat(B * L, C, seed), g = random_mat(B * L, C, seed + 1);
  const ref::Mat shift = random_mat(B, C, seed + 2), scale = random_mat(B, C, seed + 3);
  const ref::Mat r0 = random_mat(B * L, C, seed + 4);
  auto mod = [&](const ref::Mat& xi, const ref::Mat& sh, const ref::Mat& sc) {
    return flat(ref::modulate_forward(xi, sh, sc)).dot(flat(g));
  };
  const auto m = ref::modulate_backward(g, x, scale);
  expect_gradient([&](const ref::Vec& v) { return mod(as_mat(v, B * L, C), shift, scale); },
                  flat(x), flat(m.d_x), 1e-6, "modulate d_x");
  expect_gradient([&](const ref::Vec& v) { return mod(x, as_mat(v, B, C), scale); }, flat(shift),
                  flat(m.d_shift), 1e-6, "modulate d_shift");
  expect_gradient([&](const ref::Vec& v) { return mod(x, shift, as_mat(v, B, C)); }, flat(scale),
                  flat(m.d_scale), 1e-6, "modulate d_scale");
  auto gated = [&](const ref::Mat& xi, const ref::Mat& gi) {
    return flat(ref::gate_residual_forward(r0, xi, gi)).dot(flat(g));
  };
  const auto gr = ref::gate_residual_backward(g, x, scale);
  expect_gradient([&](const ref::Vec& v) { return gated(as_mat(v, B * L, C), scale); }, flat(x),
                  flat(gr.d_x), 1e-6, "gate d_x");
  expect_gradient([&](const ref::Vec& v) { return gated(x, as_mat(v, B, C)); }, flat(scale),
                  flat(gr.d_gate), 1e-6, "gate d_gate");
}

TEST(Modulate, StrideRunningPastTheBufferIsAClearError) {
  Guarded x({2, 3, 4}, "x"), out({2, 3, 4}, "out"), adaln({2, 8}, "adaln");
  const Tensor shift = adaln.tensor().view(0, {2, 4}, "shift");
  const Tensor scale = adaln.tensor().view(4, {2, 4}, "scale");
  ops::modulate_forward(ctx(), out, x, shift, scale, 8);  // fits exactly
  try {
    ops::modulate_forward(ctx(), out, x, shift, scale, 8 + 2 * Guarded::kGuard);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("'shift'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ops::modulate_forward(ctx(), out, x, shift, scale, 3), Error);  // stride < C
  Guarded wrong({2, 5}, "wrong");
  EXPECT_THROW(ops::modulate_forward(ctx(), out, x, wrong, scale, 0), Error);
}

}  // namespace
}  // namespace coamd::test
