#include "op_test.h"
#include "ops/pooling.h"
#include "ref/pooling.h"

namespace coamd::test {
namespace {

TEST(MaskedMean, ForwardAndBackwardMatchReference) {
  for (int B : {1, 4})
    for (int T : {1, 15, 17, 65})
      for (int C : {1, 16, 63}) {
        const uint64_t seed = fresh_seed();
        SCOPED_TRACE("B=" + std::to_string(B) + " T=" + std::to_string(T) +
                     " C=" + std::to_string(C) + " seed=" + std::to_string(seed));
        const std::vector<int> lengths = random_lengths(B, T, seed);
        // One-signed, so the means cannot cancel to nearly nothing.
        const ref::Mat x = random_mat(int64_t{B} * T, C, seed + 1, 0.1, 1.0);
        const ref::Mat g = random_mat(B, C, seed + 2);
        Guarded in({B, T, C}, "in"), out({B, C}, "out"), len({B}, "lengths", DType::i32),
            d_out({B, C}, "d_out"), d_in({B, T, C}, "d_in");
        in.set(x);
        len.set_i32(lengths);
        d_out.set(g);
        ops::masked_mean_forward(ctx(), out, in, len);
        ops::masked_mean_backward(ctx(), d_in, d_out, len);
        expect_nmse(out.get_mat(B, C), ref::masked_mean_forward(x, lengths), 1e-12, "out");
        expect_nmse(d_in.get_mat(int64_t{B} * T, C), ref::masked_mean_backward(g, lengths, T),
                    1e-13, "d_in");
      }
}

TEST(MaskedMean, ReferenceBackwardMatchesFiniteDifferences) {
  const int B = 3, T = 4, C = 2;
  const std::vector<int> lengths = {4, 2, 0};
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat x = random_mat(B * T, C, seed), g = random_mat(B, C, seed + 1);
  auto loss = [&](const ref::Vec& v) {
    return flat(ref::masked_mean_forward(as_mat(v, B * T, C), lengths)).dot(flat(g));
  };
  expect_gradient(loss, flat(x), flat(ref::masked_mean_backward(g, lengths, T)), 1e-6, "d_in");
}

TEST(MaskedMean, WrongShapesAreClearErrors) {
  Guarded in({2, 3, 4}, "in"), out({2, 5}, "out"), len({2}, "lengths", DType::i32);
  try {
    ops::masked_mean_forward(ctx(), out, in, len);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("'out'"), std::string::npos) << e.what();
  }
  Guarded out_ok({2, 4}, "out"), float_len({2}, "float lengths");
  EXPECT_THROW(ops::masked_mean_forward(ctx(), out_ok, in, float_len), Error);
}

}  // namespace
}  // namespace coamd::test
