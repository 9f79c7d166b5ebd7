#include <limits>
#include <random>

#include "op_test.h"
#include "ops/softmax.h"
#include "ref/softmax.h"

namespace coamd::test {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Scores with a large common offset (a naive exp overflows in float) and some -inf entries: row 0
// entirely, and about one entry in five elsewhere.
ref::Mat scores(int rows, int cols, uint64_t seed) {
  ref::Mat x = random_mat(rows, cols, seed, 95.0, 105.0);
  std::mt19937_64 rng(seed + 7);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      if (r == 0 || rng() % 5 == 0) x(r, c) = -kInf;
  return x;
}

std::string describe(int rows, int cols, uint64_t seed) {
  return "rows=" + std::to_string(rows) + " cols=" + std::to_string(cols) +
         " seed=" + std::to_string(seed);
}

TEST(Softmax, ForwardMatchesReferenceWithMaskedRows) {
  for (int cols : {1, 15, 16, 17, 63, 64, 65, 197})
    for (int rows : {1, 2, 17, 64}) {
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE(describe(rows, cols, seed));
      const ref::Mat x = scores(rows, cols, seed);
      Guarded in({rows, cols}, "in"), out({rows, cols}, "out");
      in.set(x);
      ops::softmax_forward(ctx(), out, in, cols);
      expect_nmse(out.get_mat(rows, cols), ref::softmax_forward(x), 1e-12, "out");
    }
}

TEST(Softmax, InPlaceForward) {
  const int rows = 5, cols = 33;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE(describe(rows, cols, seed));
  const ref::Mat x = scores(rows, cols, seed);
  Guarded buf({rows, cols}, "buf");
  buf.set(x);
  ops::softmax_forward(ctx(), buf, buf, cols);
  expect_nmse(buf.get_mat(rows, cols), ref::softmax_forward(x), 1e-12, "in place");
}

TEST(Softmax, MaskedForwardUsesTheLengthOfEachGroup) {
  for (int cols : {1, 16, 17, 65})
    for (int groups : {1, 3}) {
      const int per_group = 5, rows = groups * per_group;
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE(describe(rows, cols, seed));
      std::mt19937_64 rng(seed);
      std::vector<int> lengths(groups);
      // Lengths from 0 to beyond cols (clamped), the full length included.
      for (int g = 0; g < groups; ++g) lengths[g] = g == 0 ? cols : int(rng() % (cols + 3));
      const ref::Mat x = random_mat(rows, cols, seed + 1, -4.0, 4.0);
      Guarded in({rows, cols}, "in"), out({rows, cols}, "out"),
          len({groups}, "lengths", DType::i32);
      in.set(x);
      len.set_i32(lengths);
      ops::softmax_masked_forward(ctx(), out, in, len, cols, per_group);
      expect_nmse(out.get_mat(rows, cols), ref::softmax_masked_forward(x, lengths, per_group),
                  1e-12, "out");
    }
}

TEST(Softmax, BackwardMatchesReference) {
  for (int cols : {1, 15, 16, 17, 64, 65, 197})
    for (int rows : {1, 17}) {
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE(describe(rows, cols, seed));
      const ref::Mat y = ref::softmax_forward(scores(rows, cols, seed));
      const ref::Mat g = random_mat(rows, cols, seed + 1);
      Guarded out({rows, cols}, "out"), d_out({rows, cols}, "d_out"), d_in({rows, cols}, "d_in");
      out.set(y);
      d_out.set(g);
      ops::softmax_backward(ctx(), d_in, d_out, out, cols);
      const ref::Mat want = ref::softmax_backward(g, y);
      // A fully masked row (row 0) has zero gradient: compare it exactly.
      const ref::Mat got = d_in.get_mat(rows, cols);
      EXPECT_EQ(got.row(0).cwiseAbs().sum(), 0.0);
      if (rows > 1) expect_nmse(got, want, 1e-10, "d_in");
    }
}

// A dropout multiplier matrix (0 or 1 / (1 - p)) with about one entry in four dropped.
ref::Mat dropout_mask(int rows, int cols, uint64_t seed) {
  std::mt19937_64 rng(seed);
  ref::Mat m(rows, cols);
  for (int64_t i = 0; i < m.size(); ++i) m.data()[i] = rng() % 4 == 0 ? 0.0 : 1.0 / 0.75;
  return m;
}

TEST(Softmax, DropoutBackwardMatchesTheMaskedGradient) {
  for (int cols : {1, 15, 16, 17, 65, 197})
    for (int rows : {1, 17}) {
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE(describe(rows, cols, seed));
      const ref::Mat y = ref::softmax_forward(random_mat(rows, cols, seed, -3.0, 3.0));
      const ref::Mat mask = dropout_mask(rows, cols, seed + 1);
      const ref::Mat kept = y.cwiseProduct(mask), g = random_mat(rows, cols, seed + 2);
      // The independent route: through the mask, then the plain softmax backward.
      const ref::Mat want = ref::softmax_backward(g.cwiseProduct(mask), y);
      EXPECT_LE((ref::softmax_dropout_backward(g, y, kept) - want).cwiseAbs().maxCoeff(), 1e-14);
      Guarded out({rows, cols}, "out"), gk({rows, cols}, "kept"), d({rows, cols}, "d_kept");
      out.set(y);
      gk.set(kept);
      d.set(g);
      ops::softmax_dropout_backward(ctx(), d, d, out, gk, cols);  // in place
      expect_nmse(d.get_mat(rows, cols), want, 1e-10, "d_in");
    }
}

TEST(Softmax, ReferenceBackwardMatchesFiniteDifferences) {
  const int rows = 3, cols = 6;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat x = random_mat(rows, cols, seed, -2.0, 2.0), g = random_mat(rows, cols, seed + 1);
  const std::vector<int> lengths = {4, 6, 0};
  auto loss = [&](const ref::Vec& v) {
    return flat(ref::softmax_masked_forward(as_mat(v, rows, cols), lengths, 1)).dot(flat(g));
  };
  const ref::Mat y = ref::softmax_masked_forward(x, lengths, 1);
  expect_gradient(loss, flat(x), flat(ref::softmax_backward(g, y)), 1e-6, "masked softmax");
}

TEST(Softmax, ColsThatDoNotDivideTheSizeAreAnError) {
  Guarded in({4, 6}, "in"), out({4, 6}, "out");
  try {
    ops::softmax_forward(ctx(), out, in, 5);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("'in'"), std::string::npos) << e.what();
  }
  Guarded len({3}, "lengths", DType::i32);
  EXPECT_THROW(ops::softmax_masked_forward(ctx(), out, in, len, 6, 2), Error);  // 4 rows / 2 != 3
}

}  // namespace
}  // namespace coamd::test
