#include "ops/embedding.h"

#include <random>

#include "expect_error.h"
#include "op_test.h"
#include "ref/embedding.h"

namespace coamd::test {
namespace {

struct Dims {
  int n, vocab, dim;
};
// Small vocabularies force repeated ids (accumulation); dims straddle the 32-feature chunk.
const std::vector<Dims> kDims = {{1, 1, 1},   {15, 3, 17},  {16, 64, 16}, {17, 5, 63},
                                 {63, 65, 64}, {64, 2, 65}, {65, 17, 33}, {200, 7, 31}};

std::vector<int32_t> random_ids(int n, int vocab, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int32_t> dist(0, vocab - 1);
  std::vector<int32_t> ids(n);
  for (auto& id : ids) id = dist(rng);
  return ids;
}

// The forward copies rows (bound 0). The backward sums the same floats in the same order as the
// double reference only up to float rounding: NMSE ~1e-15, bound 1e-12.
TEST(Embedding, ForwardAndBackwardMatchReference) {
  for (const Dims& d : kDims) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("N=" + std::to_string(d.n) + " V=" + std::to_string(d.vocab) +
                 " D=" + std::to_string(d.dim) + " seed=" + std::to_string(seed));
    const ref::Mat table = random_mat(d.vocab, d.dim, seed);
    const ref::Mat g = random_mat(d.n, d.dim, seed + 1), grad0 = random_mat(d.vocab, d.dim, seed + 2);
    const std::vector<int32_t> ids = random_ids(d.n, d.vocab, seed + 3);
    Guarded g_table({d.vocab, d.dim}, "table"), g_ids({d.n}, "ids", DType::i32);
    Guarded out({d.n, d.dim}, "out"), d_out({d.n, d.dim}, "d_out"), d_table({d.vocab, d.dim}, "d_table");
    g_table.set(table);
    g_ids.set_i32(ids);
    d_out.set(g);
    d_table.set(grad0);
    ops::embedding_forward(ctx(), out, g_table, g_ids);
    ops::embedding_backward(ctx(), d_table, d_out, g_ids);
    expect_nmse(out.get_mat(d.n, d.dim), ref::embedding_forward(table, ids), 0.0, "forward");
    expect_nmse(d_table.get_mat(d.vocab, d.dim), ref::embedding_backward(grad0, g, ids), 1e-12,
                "backward (accumulating)");
  }
}

TEST(Embedding, BackwardIsBitIdenticalAcrossRuns) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int n = 300, vocab = 4, dim = 40;
  Guarded g_ids({n}, "ids", DType::i32), d_out({n, dim}, "d_out");
  Guarded first({vocab, dim}, "first"), second({vocab, dim}, "second");
  g_ids.set_i32(random_ids(n, vocab, seed));
  d_out.set(random_mat(n, dim, seed + 1));
  fill(ctx(), first, 0.0f);
  fill(ctx(), second, 0.0f);
  ops::embedding_backward(ctx(), first, d_out, g_ids);
  ops::embedding_backward(ctx(), second, d_out, g_ids);
  EXPECT_EQ((first.get() - second.get()).cwiseAbs().maxCoeff(), 0.0);
}

TEST(Embedding, ReferenceBackwardMatchesFiniteDifferences) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int n = 9, vocab = 4, dim = 3;
  const std::vector<int32_t> ids = random_ids(n, vocab, seed);
  const ref::Mat g = random_mat(n, dim, seed + 1);
  const ref::Vec table = random_vec(vocab * dim, seed + 2);
  const auto loss = [&](const ref::Vec& t) {
    return flat(ref::embedding_forward(as_mat(t, vocab, dim), ids)).dot(flat(g));
  };
  expect_gradient(loss, table, flat(ref::embedding_backward(ref::Mat::Zero(vocab, dim), g, ids)),
                  1e-6, "embedding");
}

TEST(Embedding, BadIdsAndShapesAreClearErrors) {
  Guarded table({5, 4}, "table"), out({3, 4}, "out"), wrong({3, 5}, "out_wide");
  Guarded ids({3}, "ids", DType::i32), float_ids({3}, "float_ids");
  for (int32_t bad : {5, -1}) {
    ids.set_i32({0, bad, 2});
    expect_error_naming([&] { ops::embedding_forward(ctx(), out, table, ids); }, "ids");
    expect_error_naming([&] { ops::embedding_forward(ctx(), out, table, ids, {0, bad, 2}); }, "ids");
  }
  expect_error_naming([&] { ops::embedding_forward(ctx(), out, table, ids, {0, 1}); }, "ids");
  ids.set_i32({0, 1, 2});
  expect_error_naming([&] { ops::embedding_forward(ctx(), wrong, table, ids); }, "out_wide");
  expect_error_naming([&] { ops::embedding_forward(ctx(), out, table, float_ids); }, "float_ids");
  expect_error_naming([&] { ops::embedding_backward(ctx(), table, wrong, ids); }, "out_wide");
}

}  // namespace
}  // namespace coamd::test
