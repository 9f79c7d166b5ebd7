#include "ops/upsample.h"

#include "expect_error.h"
#include "op_test.h"
#include "ref/upsample.h"

namespace coamd::test {
namespace {

struct Dims {
  int64_t b, t, c;
};
const std::vector<Dims> kDims = {{1, 1, 1}, {2, 15, 17}, {3, 16, 64}, {1, 65, 63}, {2, 17, 16}, {1, 64, 65}};

std::string trace(const Dims& d, uint64_t seed) {
  return "B=" + std::to_string(d.b) + " T=" + std::to_string(d.t) + " C=" + std::to_string(d.c) +
         " seed=" + std::to_string(seed);
}

// The forward copies (bound 0); the backward adds two floats once (NMSE ~1e-15, bound 1e-12).
TEST(Upsample, ForwardAndBackwardMatchReference) {
  for (const Dims& d : kDims) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(trace(d, seed));
    const int64_t frames = d.b * d.t;
    const ref::Mat x = random_mat(frames, d.c, seed), g = random_mat(2 * frames, d.c, seed + 1);
    Guarded in({d.b, d.t, d.c}, "in"), out({d.b, 2 * d.t, d.c}, "out");
    Guarded d_out({d.b, 2 * d.t, d.c}, "d_out"), d_in({d.b, d.t, d.c}, "d_in");
    in.set(x);
    d_out.set(g);
    ops::upsample2x_forward(ctx(), out, in);
    ops::upsample2x_backward(ctx(), d_in, d_out);
    expect_nmse(out.get_mat(2 * frames, d.c), ref::upsample2x_forward(x), 0.0, "forward");
    expect_nmse(d_in.get_mat(frames, d.c), ref::upsample2x_backward(g), 1e-12, "backward");
  }
}

TEST(Upsample, ReferenceBackwardMatchesFiniteDifferences) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int64_t frames = 2 * 3, c = 5;
  const ref::Mat g = random_mat(2 * frames, c, seed);
  const ref::Vec x = random_vec(frames * c, seed + 1);
  expect_gradient(
      [&](const ref::Vec& v) { return flat(ref::upsample2x_forward(as_mat(v, frames, c))).dot(flat(g)); },
      x, flat(ref::upsample2x_backward(g)), 1e-6, "upsample2x");
}

TEST(Upsample, ShapeMismatchNamesTheTensor) {
  Guarded in({2, 4, 3}, "in"), same_t({2, 4, 3}, "out_same_t"), flat_in({8, 3}, "in_2d");
  expect_error_naming([&] { ops::upsample2x_forward(ctx(), same_t, in); }, "out_same_t");
  expect_error_naming([&] { ops::upsample2x_forward(ctx(), same_t, flat_in); }, "in_2d");
  expect_error_naming([&] { ops::upsample2x_backward(ctx(), in, same_t); }, "out_same_t");
}

}  // namespace
}  // namespace coamd::test
