#include "ops/reduce.h"

#include <cmath>

#include "expect_error.h"
#include "op_test.h"
#include "ref/reduce.h"

namespace coamd::test {
namespace {

// Float sums of at most a few hundred one-signed terms (so that a single-column sum cannot
// cancel to nearly nothing): relative error ~1e-7, NMSE ~1e-14; bound 1e-12. Rows beyond 64 take
// the two-stage path (partial sums per 64-row chunk), columns at the edges of the 16-column
// blocks.
TEST(ColumnSums, MatchReferenceAndAccumulate) {
  for (int rows : {1, 15, 16, 17, 63, 64, 65, 200})
    for (int cols : {1, 15, 16, 17, 63, 64, 65}) {
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE("rows=" + std::to_string(rows) + " cols=" + std::to_string(cols) +
                   " seed=" + std::to_string(seed));
      const ref::Mat x = random_mat(rows, cols, seed, 0.1, 1.0);
      const ref::Vec before = random_vec(cols, seed + 1, 0.1, 1.0);
      Guarded in({rows, cols}, "in"), out({cols}, "out"), acc({cols}, "acc");
      in.set(x);
      acc.set(before);
      ops::column_sums(ctx(), out, in, rows, cols, false);
      ops::column_sums(ctx(), acc, in, rows, cols, true);
      expect_nmse(out.get(), ref::column_sums(x), 1e-12, "column_sums");
      expect_nmse(acc.get(), before + ref::column_sums(x), 1e-12, "column_sums accumulate");
    }
}

TEST(ColumnSums, IsBitIdenticalAcrossRuns) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int rows = 1000, cols = 70;
  Guarded in({rows, cols}, "in"), first({cols}, "first"), second({cols}, "second");
  in.set(random_mat(rows, cols, seed));
  ops::column_sums(ctx(), first, in, rows, cols, false);
  ops::column_sums(ctx(), second, in, rows, cols, false);
  const ref::Vec a = first.get(), b = second.get();
  for (int c = 0; c < cols; ++c) EXPECT_EQ(a[c], b[c]) << "column " << c;
}

// A float sum of n positive terms in chains of at most c additions errs by at most c 2^-24
// relative; the square root halves that. The chains: a partial's float4 lane, then one of the
// sixteen running sums over the partials, then at most 32 more (pair sums, tails, the square root). A partial lost or counted
// twice errs by 1 / parts, orders of magnitude above the bound.
double l2_norm_bound(int64_t n) {
  const double parts = static_cast<double>(ops::l2_norm_scratch_size(n));
  const double chain = std::ceil(n / parts / 4) + std::ceil(parts / 16) + 32;
  return std::pow(chain * 0x1p-24 / 2, 2);
}

TEST(L2Norm, MatchesReference) {
  for (int64_t n : {1, 15, 16, 17, 63, 64, 65, 100003}) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("n=" + std::to_string(n) + " seed=" + std::to_string(seed));
    const ref::Vec x = random_vec(n, seed);
    Guarded in({n}, "in"), out({1}, "out");
    Guarded scratch({int64_t(ops::l2_norm_scratch_size(n))}, "scratch");
    in.set(x);
    ops::l2_norm(ctx(), out, in, scratch);
    expect_nmse(out.get(), ref::Vec::Constant(1, ref::l2_norm(x)), l2_norm_bound(n), "l2_norm");
  }
}

TEST(ColumnSums, WrongShapesAreClearErrors) {
  Guarded in({4, 3}, "in"), out({2}, "out_short");
  expect_error_naming([&] { ops::column_sums(ctx(), out, in, 4, 3, false); }, "out_short");
  expect_error_naming([&] { ops::column_sums(ctx(), in, in, 5, 3, false); }, "in");
}

}  // namespace
}  // namespace coamd::test
