#include "ops/dropout.h"

#include <cmath>
#include <cstring>

#include "expect_error.h"
#include "op_test.h"
#include "ops/philox.h"
#include "ref/dropout.h"

namespace coamd::test {
namespace {

namespace philox = ops::philox;

// Offsets inside a Philox block, across blocks and far into the stream.
const std::vector<uint64_t> kOffsets = {0, 1, 3, 6, (1ull << 40) + 5};

std::string trace(int n, uint64_t offset, uint64_t seed) {
  return "n=" + std::to_string(n) + " offset=" + std::to_string(offset) +
         " seed=" + std::to_string(seed);
}

uint32_t bits_of(float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  return u;
}

// Elements of a device result (floats held in a Vec) whose bits differ from want.
int64_t bit_mismatches(const ref::Vec& got, const std::vector<float>& want) {
  int64_t count = 0;
  for (size_t i = 0; i < want.size(); ++i)
    count += bits_of(static_cast<float>(got[i])) != bits_of(want[i]);
  return count;
}

// Published known answers of Philox4x32-10 (Random123's kat_vectors).
struct KnownAnswer {
  philox::Block ctr;
  uint32_t k0, k1;
  philox::Block want;
};
const KnownAnswer kKnownAnswers[] = {
    {{0, 0, 0, 0}, 0, 0, {0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8}},
    {{0xffffffff, 0xffffffff, 0xffffffff, 0xffffffff},
     0xffffffff,
     0xffffffff,
     {0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd}},
    {{0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344},
     0xa4093822,
     0x299f31d0,
     {0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1}},
};

TEST(Philox, HostMatchesPublishedKnownAnswers) {
  for (const auto& kat : kKnownAnswers) EXPECT_EQ(philox::philox4x32_10(kat.ctr, kat.k0, kat.k1), kat.want);
}

TEST(Philox, DeviceMatchesPublishedKnownAnswers) {
  // The device function runs sixteen blocks in lanes: every lane gets the answer's counter and
  // must give its words (out[64 k + 16 word + lane]).
  cl::Program program = ctx().build_program("philox_kat.cl", R"(
#include "philox.clh"
__kernel void kat(ITENSOR(out), ITENSOR(in)) {
  BIND_INT(out); BIND_INT(in);
  const int k = get_global_id(0);
  __global const uint* v = (__global const uint*)in + 6 * k;
  uint16 x = (uint16)(v[0]), y = (uint16)(v[1]), z = (uint16)(v[2]), w = (uint16)(v[3]);
  philox4x32_10(&x, &y, &z, &w, v[4], v[5]);
  __global uint* r = (__global uint*)out + 64 * k;
  vstore16(x, 0, r);
  vstore16(y, 1, r);
  vstore16(z, 2, r);
  vstore16(w, 3, r);
}
)");
  const int count = static_cast<int>(std::size(kKnownAnswers));
  std::vector<int32_t> in;
  for (const auto& kat : kKnownAnswers) {
    for (uint32_t c : kat.ctr) in.push_back(static_cast<int32_t>(c));
    in.push_back(static_cast<int32_t>(kat.k0));
    in.push_back(static_cast<int32_t>(kat.k1));
  }
  Guarded g_in({6 * count}, "kat_in", DType::i32), g_out({64 * count}, "kat_out", DType::i32);
  g_in.set_i32(in);
  cl::Kernel kernel(program, "kat");
  const Tensor& out = g_out.tensor();
  const Tensor& input = g_in.tensor();
  ASSERT_EQ(kernel.setArg(0, out.buffer), CL_SUCCESS);
  ASSERT_EQ(kernel.setArg(1, static_cast<cl_ulong>(out.offset)), CL_SUCCESS);
  ASSERT_EQ(kernel.setArg(2, input.buffer), CL_SUCCESS);
  ASSERT_EQ(kernel.setArg(3, static_cast<cl_ulong>(input.offset)), CL_SUCCESS);
  ctx().enqueue(kernel, "philox_kat.kat", Range::linear(count, 1));
  const std::vector<int32_t> got = g_out.get_i32();
  for (int k = 0; k < count; ++k)
    for (int w = 0; w < 4; ++w)
      for (int lane = 0; lane < 16; ++lane)
        EXPECT_EQ(static_cast<uint32_t>(got[64 * k + 16 * w + lane]), kKnownAnswers[k].want[w])
            << "vector " << k << " word " << w << " lane " << lane;
}

// The device keeps exactly the host mask and scales by the same float: outputs are bit-identical
// to the float computation, and within 1e-13 NMSE of the double reference.
TEST(Dropout, ForwardMatchesHostPhiloxBitExactly) {
  for (int n : {1, 15, 16, 17, 63, 64, 65, 1000, 5000}) {
    for (uint64_t offset : kOffsets) {
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE(trace(n, offset, seed));
      const float p = 0.3f;
      const ref::Vec x = random_vec(n, seed + 1);
      Guarded in({n}, "in"), out({n}, "out");
      in.set(x);
      ops::dropout_forward(ctx(), out, in, p, seed, offset);
      const ref::Vec got = out.get();
      const ref::Vec mask = ref::dropout_mask(n, p, seed, offset);
      const float scale = static_cast<float>(1.0 / (1.0 - p));
      std::vector<float> want(n);
      for (int i = 0; i < n; ++i) want[i] = mask[i] != 0 ? static_cast<float>(x[i]) * scale : 0.0f;
      EXPECT_EQ(bit_mismatches(got, want), 0);
      expect_nmse(got, ref::dropout_forward(x, p, seed, offset), 1e-13, "dropout_forward");
    }
  }
}

// The fused residual form equals residual + the host-masked product, bit for bit (the same float
// operations as dropout_forward then add_forward), also in place on the residual and at p = 0.
TEST(Dropout, AddForwardMatchesHostPhiloxBitExactly) {
  for (int n : {1, 15, 16, 17, 63, 64, 65, 1000, 5000}) {
    for (uint64_t offset : kOffsets) {
      for (float p : {0.3f, 0.0f}) {
        const uint64_t seed = fresh_seed();
        SCOPED_TRACE(trace(n, offset, seed) + " p=" + std::to_string(p));
        // Positive terms: a sum that cancels to near zero would turn the rounding of x * scale
        // into any relative error (CI saw NMSE 3e-12 at n = 1); the bit check covers the rest.
        const ref::Vec x = random_vec(n, seed + 1, 0.1, 1.0), r = random_vec(n, seed + 2, 0.1, 1.0);
        Guarded in({n}, "in"), residual({n}, "residual"), out({n}, "out");
        in.set(x);
        residual.set(r);
        ops::dropout_add_forward(ctx(), out, residual, in, p, seed, offset);
        const ref::Vec mask = ref::dropout_mask(n, p, seed, offset);
        const float scale = static_cast<float>(1.0 / (1.0 - p));
        std::vector<float> want(n);
        for (int i = 0; i < n; ++i)
          want[i] = static_cast<float>(r[i]) +
                    (mask[i] != 0 ? static_cast<float>(x[i]) * scale : 0.0f);
        EXPECT_EQ(bit_mismatches(out.get(), want), 0);
        expect_nmse(out.get(), r + ref::dropout_forward(x, p, seed, offset), 1e-13,
                    "dropout_add_forward");
        ops::dropout_add_forward(ctx(), residual, residual, in, p, seed, offset);
        EXPECT_EQ(bit_mismatches(residual.get(), want), 0) << "in place";
      }
    }
  }
}

TEST(Dropout, BackwardRegeneratesTheForwardMask) {
  for (int n : {1, 17, 64, 4097}) {
    const uint64_t seed = fresh_seed(), offset = seed % 1000;
    SCOPED_TRACE(trace(n, offset, seed));
    const float p = 0.5f;
    const ref::Vec g = random_vec(n, seed + 1);
    Guarded d_out({n}, "d_out"), d_in({n}, "d_in");
    d_out.set(g);
    ops::dropout_backward(ctx(), d_in, d_out, p, seed, offset);
    expect_nmse(d_in.get(), ref::dropout_backward(g, p, seed, offset), 1e-13, "dropout_backward");
    // In place, as the training loop may call it.
    ops::dropout_backward(ctx(), d_out, d_out, p, seed, offset);
    expect_nmse(d_out.get(), ref::dropout_backward(g, p, seed, offset), 1e-13, "in place");
  }
}

TEST(Dropout, SameSeedRepeatsAndOtherSeedsOrOffsetsDiffer) {
  const int n = 4096;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  Guarded in({n}, "in"), a({n}, "a"), b({n}, "b"), c({n}, "c"), d({n}, "d");
  in.set(ref::Vec(ref::Vec::Ones(n)));
  ops::dropout_forward(ctx(), a, in, 0.5f, seed, 0);
  ops::dropout_forward(ctx(), b, in, 0.5f, seed, 0);
  ops::dropout_forward(ctx(), c, in, 0.5f, seed + 1, 0);
  ops::dropout_forward(ctx(), d, in, 0.5f, seed, n);
  const ref::Vec va = a.get(), vb = b.get(), vc = c.get(), vd = d.get();
  EXPECT_EQ((va - vb).cwiseAbs().maxCoeff(), 0.0) << "same seed and offset must repeat";
  // Independent masks at p = 0.5 disagree on about n / 2 elements; n / 4 is > 30 sigma away.
  EXPECT_GT(((va - vc).array() != 0).count(), n / 4) << "another seed";
  EXPECT_GT(((va - vd).array() != 0).count(), n / 4) << "another offset";
}

// The kept fraction of n Bernoulli(1 - p) draws lies within 6 sigma = 6 sqrt(p (1 - p) / n).
TEST(Dropout, KeptFractionWithinStatisticalBounds) {
  const int n = 200000;
  Guarded in({n}, "in"), out({n}, "out");
  in.set(ref::Vec(ref::Vec::Ones(n)));
  for (float p : {0.1f, 0.2f, 0.5f, 0.9f}) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("p=" + std::to_string(p) + " seed=" + std::to_string(seed));
    ops::dropout_forward(ctx(), out, in, p, seed, seed >> 20);
    const ref::Vec got = out.get();
    const double kept = static_cast<double>((got.array() != 0).count()) / n;
    EXPECT_NEAR(kept, 1.0 - p, 6 * std::sqrt(p * (1.0 - p) / n));
    // Kept elements carry the expectation-preserving scale.
    EXPECT_NEAR(got.mean(), 1.0, 6 * std::sqrt(p / (1.0 - p) / n));
  }
}

TEST(Dropout, ZeroProbabilityCopiesAndOneGivesZeros) {
  const int n = 65;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Vec x = random_vec(n, seed);
  Guarded in({n}, "in"), out({n}, "out");
  in.set(x);
  ops::dropout_forward(ctx(), out, in, 0.0f, seed, 0);
  EXPECT_EQ((out.get() - x).cwiseAbs().maxCoeff(), 0.0);
  ops::dropout_forward(ctx(), in, in, 0.0f, seed, 0);  // in place: nothing to do
  EXPECT_EQ((in.get() - x).cwiseAbs().maxCoeff(), 0.0);
  ops::dropout_forward(ctx(), out, in, 1.0f, seed, 0);
  EXPECT_EQ(out.get().cwiseAbs().maxCoeff(), 0.0);
}

// With the mask fixed by (seed, offset), dropout is linear: FD agree to rounding (bound 1e-6).
TEST(Dropout, ReferenceBackwardMatchesFiniteDifferences) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int n = 33;
  const float p = 0.4f;
  const ref::Vec x = random_vec(n, seed), g = random_vec(n, seed + 1);
  expect_gradient([&](const ref::Vec& v) { return ref::dropout_forward(v, p, seed, 7).dot(g); }, x,
                  ref::dropout_backward(g, p, seed, 7), 1e-6, "dropout");
}

// Noise errors are normalised by the distribution's second moment E[x^2], not by the sample's:
// a short sample can sit near zero (x = mean + std z with z = -mean / std), where the float
// rounding of the affine step alone gives any per-sample NMSE (CI saw 3e-10 at n = 1).
void expect_noise_error(const ref::Vec& got, const ref::Vec& want, double second_moment,
                        double bound, const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  EXPECT_TRUE(got.allFinite()) << what << ": NaN/Inf (unwritten elements)";
  const double e = (got - want).squaredNorm() / (second_moment * static_cast<double>(got.size()));
  EXPECT_LE(e, bound) << what << ": squared error / (n E[x^2]) = " << e << " exceeds " << bound;
}

// Box-Muller in float (sqrt and the kernel's series log, cos, sin) against double: measured
// <= 1e-13, bound 1e-11. Uniform: one float rounding, bound 1e-12.
TEST(Noise, GaussianAndUniformMatchReference) {
  const double mean = 0.5, sigma = 2.0, lo = -1.5, hi = 2.5;
  for (int n : {1, 15, 16, 17, 63, 64, 65, 1000, 5000}) {
    for (uint64_t offset : kOffsets) {
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE(trace(n, offset, seed));
      Guarded normal({n}, "normal"), uniform({n}, "uniform");
      ops::gaussian_noise(ctx(), normal, seed, offset, static_cast<float>(mean),
                          static_cast<float>(sigma));
      ops::uniform_noise(ctx(), uniform, seed, offset, static_cast<float>(lo),
                         static_cast<float>(hi));
      expect_noise_error(normal.get(), ref::gaussian_noise(n, seed, offset, mean, sigma),
                         mean * mean + sigma * sigma, 1e-11, "gaussian");
      expect_noise_error(uniform.get(), ref::uniform_noise(n, seed, offset, lo, hi),
                         (lo * lo + lo * hi + hi * hi) / 3.0, 1e-12, "uniform");
    }
  }
}

// Sample moments of n draws within 6 sigma: the mean within 6 std / sqrt(n), the standard
// deviation within 6 std / sqrt(2 n) (normal) or the variance within 6 sqrt(var4 / n) (uniform).
TEST(Noise, MomentsWithinStatisticalBounds) {
  const int n = 200000;
  Guarded out({n}, "noise");
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const double mean = -0.25, sigma = 1.5;
  ops::gaussian_noise(ctx(), out, seed, 3, static_cast<float>(mean), static_cast<float>(sigma));
  ref::Vec z = out.get();
  double m = z.mean(), s = std::sqrt((z.array() - m).square().sum() / (n - 1));
  EXPECT_NEAR(m, mean, 6 * sigma / std::sqrt(n));
  EXPECT_NEAR(s, sigma, 6 * sigma / std::sqrt(2.0 * n));
  // The smallest uniform, 2^-24, caps the Box-Muller radius at sqrt(48 ln 2) = 5.77.
  EXPECT_LE((z.array() - mean).abs().maxCoeff(), 5.77 * sigma);

  const double lo = -1.0, hi = 3.0, width = hi - lo;
  ops::uniform_noise(ctx(), out, seed, 5, static_cast<float>(lo), static_cast<float>(hi));
  z = out.get();
  EXPECT_GE(z.minCoeff(), lo);
  EXPECT_LT(z.maxCoeff(), hi);
  m = z.mean();
  const double var = (z.array() - m).square().sum() / (n - 1);
  EXPECT_NEAR(m, (lo + hi) / 2, 6 * width / std::sqrt(12.0 * n));
  // Var of the sample variance of U(0, w): (mu4 - sigma^4) / n = (w^4 / 80 - w^4 / 144) / n.
  EXPECT_NEAR(var, width * width / 12, 6 * width * width * std::sqrt((1.0 / 80 - 1.0 / 144) / n));
}

TEST(Dropout, BadArgumentsAreClearErrors) {
  Guarded in({16}, "in"), out({17}, "out_odd");
  expect_error_naming([&] { ops::dropout_forward(ctx(), out, in, 0.1f, 1, 0); }, "out_odd");
  expect_error_naming([&] { ops::dropout_backward(ctx(), in, out, 0.1f, 1, 0); }, "out_odd");
  expect_error_naming([&] { ops::dropout_add_forward(ctx(), in, out, in, 0.1f, 1, 0); }, "out_odd");
  try {
    ops::dropout_forward(ctx(), in, in, 1.5f, 1, 0);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("dropout_forward"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace coamd::test
