#include "op_test.h"
#include "ops/cosine_similarity.h"
#include "ref/cosine_similarity.h"

namespace coamd::test {
namespace {

TEST(CosineSimilarity, ForwardAndBackwardMatchReference) {
  const double eps = 1e-8;
  // D = 1, where the gradient vanishes identically, is covered by test_l2_normalize.
  for (int N : {1, 17, 32})
    for (int M : {1, 16, 33})
      for (int D : {3, 65, 512}) {
        const uint64_t seed = fresh_seed();
        SCOPED_TRACE("N=" + std::to_string(N) + " M=" + std::to_string(M) +
                     " D=" + std::to_string(D) + " seed=" + std::to_string(seed));
        // Positive entries keep every cosine well away from 0 (a relative error there is large).
        const ref::Mat a = random_mat(N, D, seed, 0.1, 1.0),
                       b = random_mat(M, D, seed + 1, 0.1, 1.0);
        const ref::Mat g = random_mat(N, M, seed + 2);
        Guarded ga({N, D}, "a"), gb({M, D}, "b"), out({N, M}, "out"), an({N, D}, "a_normalized"),
            bn({M, D}, "b_normalized"), a_norm({N}, "a_norm"), b_norm({M}, "b_norm"),
            d_out({N, M}, "d_out"), d_a({N, D}, "d_a"), d_b({M, D}, "d_b");
        ga.set(a);
        gb.set(b);
        d_out.set(g);
        ops::cosine_similarity_forward(ctx(), out, an, bn, a_norm, b_norm, ga, gb, float(eps));
        ops::cosine_similarity_backward(ctx(), d_a, d_b, d_out, an, bn, a_norm, b_norm);
        const auto want = ref::cosine_similarity_forward(a, b, eps);
        expect_nmse(out.get_mat(N, M), want.out, 1e-11, "out");
        expect_nmse(an.get_mat(N, D), want.a_normalized, 1e-12, "a_normalized");
        expect_nmse(b_norm.get(), want.b_norm, 1e-12, "b_norm");
        const auto grads = ref::cosine_similarity_backward(g, want.a_normalized, want.b_normalized,
                                                           want.a_norm, want.b_norm);
        expect_nmse(d_a.get_mat(N, D), grads.d_a, 1e-9, "d_a");
        expect_nmse(d_b.get_mat(M, D), grads.d_b, 1e-9, "d_b");
      }
}

TEST(CosineSimilarity, ReferenceBackwardMatchesFiniteDifferences) {
  const int N = 3, M = 4, D = 5;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat a = random_mat(N, D, seed), b = random_mat(M, D, seed + 1);
  const ref::Mat g = random_mat(N, M, seed + 2);
  const auto fwd = ref::cosine_similarity_forward(a, b, 1e-8);
  const auto grads = ref::cosine_similarity_backward(g, fwd.a_normalized, fwd.b_normalized,
                                                     fwd.a_norm, fwd.b_norm);
  auto loss = [&](const ref::Mat& ai, const ref::Mat& bi) {
    return flat(ref::cosine_similarity_forward(ai, bi, 1e-8).out).dot(flat(g));
  };
  expect_gradient([&](const ref::Vec& v) { return loss(as_mat(v, N, D), b); }, flat(a),
                  flat(grads.d_a), 1e-6, "d_a");
  expect_gradient([&](const ref::Vec& v) { return loss(a, as_mat(v, M, D)); }, flat(b),
                  flat(grads.d_b), 1e-6, "d_b");
}

TEST(CosineSimilarity, MismatchedWidthsAreAClearError) {
  Guarded a({3, 4}, "a"), b({2, 5}, "b"), out({3, 2}, "out"), an({3, 4}, "an"), bn({2, 5}, "bn"),
      na({3}, "na"), nb({2}, "nb");
  try {
    ops::cosine_similarity_forward(ctx(), out, an, bn, na, nb, a, b, 1e-8f);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("'b'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace coamd::test
