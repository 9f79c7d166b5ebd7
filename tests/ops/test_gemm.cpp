#include "blas/gemm.h"

#include "op_test.h"

namespace coamd::test {
namespace {

struct GemmCase {
  int m, n, k;
  Trans ta, tb;
};

ref::Mat op(const ref::Mat& x, Trans t) { return t == Trans::yes ? ref::Mat(x.transpose()) : x; }

TEST(Gemm, MatchesReferenceAcrossEdgesAndTransposes) {
  std::vector<GemmCase> cases;
  for (int m : {1, 17, 64, 65})
    for (int n : {1, 16, 63})
      for (int k : {1, 15, 65})
        for (Trans ta : {Trans::no, Trans::yes})
          for (Trans tb : {Trans::no, Trans::yes}) cases.push_back({m, n, k, ta, tb});
  for (const auto& c : cases) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("m=" + std::to_string(c.m) + " n=" + std::to_string(c.n) + " k=" +
                 std::to_string(c.k) + " ta=" + std::to_string(c.ta == Trans::yes) +
                 " tb=" + std::to_string(c.tb == Trans::yes) + " seed=" + std::to_string(seed));
    const ref::Mat a = c.ta == Trans::no ? random_mat(c.m, c.k, seed) : random_mat(c.k, c.m, seed);
    const ref::Mat b = c.tb == Trans::no ? random_mat(c.k, c.n, seed + 1) : random_mat(c.n, c.k, seed + 1);
    const ref::Mat c0 = random_mat(c.m, c.n, seed + 2);
    Guarded ga({a.rows(), a.cols()}, "A"), gb({b.rows(), b.cols()}, "B"), gc({c.m, c.n}, "C");
    ga.set(a);
    gb.set(b);
    gc.set(c0);
    gemm(ctx(), dense_gemm(c.ta, c.tb, c.m, c.n, c.k), 0.75f, ga, gb, 0.5f, gc);
    const ref::Mat want = 0.75 * op(a, c.ta) * op(b, c.tb) + 0.5 * c0;
    expect_nmse(gc.get_mat(c.m, c.n), want, 1e-11, "gemm");
  }
}

TEST(Gemm, StridedBatchedMatchesReference) {
  const int batch = 5, m = 17, n = 15, k = 33;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat a = random_mat(batch * m, k, seed), b = random_mat(batch * n, k, seed + 1);
  Guarded ga({batch * m, k}, "A"), gb({batch * n, k}, "B"), gc({batch * m, n}, "C");
  ga.set(a);
  gb.set(b);
  gemm_strided_batched(ctx(), dense_gemm(Trans::no, Trans::yes, m, n, k), 1.0f, ga, m * k, gb,
                       n * k, 0.0f, gc, m * n, batch);
  ref::Mat want(batch * m, n);
  for (int i = 0; i < batch; ++i)
    want.block(i * m, 0, m, n) = a.block(i * m, 0, m, k) * b.block(i * n, 0, n, k).transpose();
  expect_nmse(gc.get_mat(batch * m, n), want, 1e-11, "gemm_strided_batched");
}

TEST(Gemm, UndersizedOperandIsAnError) {
  Guarded a({4, 4}, "A"), b({4, 4}, "B"), c({4, 3}, "C");
  EXPECT_THROW(gemm(ctx(), dense_gemm(Trans::no, Trans::no, 4, 4, 4), 1.0f, a, b, 0.0f, c), Error);
  EXPECT_THROW(gemm_strided_batched(ctx(), dense_gemm(Trans::no, Trans::no, 2, 2, 2), 1.0f, a, 4, b,
                                    4, 0.0f, c, 0, 2),
               Error);
}

}  // namespace
}  // namespace coamd::test
