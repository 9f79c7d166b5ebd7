#include "ops/sinusoidal.h"

#include "expect_error.h"
#include "op_test.h"
#include "ref/sinusoidal.h"

namespace coamd::test {
namespace {

// Float angles: the error grows with the position (angle ulp 5e-4 at 5000). Bounds: 1e-10 up to
// position ~200 (measured 1e-12), 1e-8 at 4900 (measured 2e-9; 5000 is the spec's max_len).
TEST(Sinusoidal, PositionsMatchReference) {
  struct Case {
    int length, dim, start;
    double bound;
  };
  const std::vector<Case> cases = {{1, 1, 0, 1e-10},   {15, 16, 0, 1e-10},   {16, 17, 0, 1e-10},
                                   {17, 64, 0, 1e-10},  {63, 65, 0, 1e-10},   {65, 63, 1, 1e-10},
                                   {49, 1024, 0, 1e-10}, {64, 512, 4900, 1e-8}, {197, 512, 0, 1e-10}};
  for (const Case& c : cases) {
    SCOPED_TRACE("L=" + std::to_string(c.length) + " D=" + std::to_string(c.dim) +
                 " start=" + std::to_string(c.start));
    Guarded out({c.length, c.dim}, "pe");
    ops::sinusoidal_positions(ctx(), out, c.start);
    expect_nmse(out.get_mat(c.length, c.dim), ref::sinusoidal_positions(c.length, c.dim, c.start),
                c.bound, "sinusoidal_positions");
  }
}

// t in [0, 1] (the flow head): measured 1e-15, bound 1e-12; t up to 1000 (DDPM-style):
// measured 1e-10, bound 1e-9. Dims 31-35 straddle the kernel's 16-frequency vectors.
TEST(Sinusoidal, TimestepEmbeddingMatchesReference) {
  for (double t_max : {1.0, 1000.0}) {
    for (int n : {1, 16, 17, 65}) {
      for (int dim : {1, 2, 15, 16, 31, 32, 33, 34, 35, 63, 64, 256}) {
        const uint64_t seed = fresh_seed();
        SCOPED_TRACE("t_max=" + std::to_string(t_max) + " N=" + std::to_string(n) +
                     " dim=" + std::to_string(dim) + " seed=" + std::to_string(seed));
        const ref::Vec t = random_vec(n, seed, 0.0, t_max);
        Guarded g_t({n}, "t"), out({n, dim}, "emb");
        g_t.set(t);
        ops::timestep_embedding(ctx(), out, g_t);
        expect_nmse(out.get_mat(n, dim), ref::timestep_embedding(t, dim), t_max > 1 ? 1e-9 : 1e-12,
                    "timestep_embedding");
      }
    }
  }
}

TEST(Sinusoidal, ShapeMismatchNamesTheTensor) {
  Guarded t({4}, "t"), out({5, 8}, "emb_rows"), flat_pe({8}, "pe_1d");
  expect_error_naming([&] { ops::timestep_embedding(ctx(), out, t); }, "emb_rows");
  expect_error_naming([&] { ops::sinusoidal_positions(ctx(), flat_pe); }, "pe_1d");
}

}  // namespace
}  // namespace coamd::test
