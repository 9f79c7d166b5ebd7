#include "ops/concat.h"

#include "expect_error.h"
#include "op_test.h"
#include "ref/concat.h"

namespace coamd::test {
namespace {

// Part widths at vector edges, with a zero-width part in the middle.
const std::vector<std::vector<int64_t>> kWidths = {{1}, {15, 16, 17}, {63, 0, 64, 65}, {3, 1}};

std::vector<std::unique_ptr<Guarded>> guarded_parts(int64_t rows, const std::vector<int64_t>& widths,
                                                    const char* name) {
  std::vector<std::unique_ptr<Guarded>> parts;
  for (size_t i = 0; i < widths.size(); ++i)
    parts.push_back(std::make_unique<Guarded>(Shape{rows, widths[i]}, name + std::to_string(i)));
  return parts;
}

std::vector<Tensor> tensors(const std::vector<std::unique_ptr<Guarded>>& parts) {
  std::vector<Tensor> t;
  for (const auto& p : parts) t.push_back(p->tensor());
  return t;
}

int64_t total(const std::vector<int64_t>& widths) {
  int64_t sum = 0;
  for (int64_t w : widths) sum += w;
  return sum;
}

// Pure data movement: results are exact (bound 0).
TEST(Concat, ForwardAndBackwardMatchReference) {
  for (int rows : kEdgeSizes) {
    for (const auto& widths : kWidths) {
      const uint64_t seed = fresh_seed();
      SCOPED_TRACE("rows=" + std::to_string(rows) + " parts=" + std::to_string(widths.size()) +
                   " width=" + std::to_string(total(widths)) + " seed=" + std::to_string(seed));
      const int64_t width = total(widths);
      std::vector<ref::Mat> values;
      auto parts = guarded_parts(rows, widths, "part");
      for (size_t i = 0; i < widths.size(); ++i) {
        values.push_back(random_mat(rows, widths[i], seed + i));
        parts[i]->set(values[i]);
      }
      Guarded out({rows, width}, "out");
      ops::concat_forward(ctx(), out, tensors(parts));
      expect_nmse(out.get_mat(rows, width), ref::concat_forward(values), 0.0, "concat_forward");

      const ref::Mat g = random_mat(rows, width, seed + 100);
      Guarded d_out({rows, width}, "d_out");
      d_out.set(g);
      auto d_parts = guarded_parts(rows, widths, "d_part");
      ops::concat_backward(ctx(), tensors(d_parts), d_out);
      const std::vector<ref::Mat> want = ref::concat_backward(g, widths);
      for (size_t i = 0; i < widths.size(); ++i)
        expect_nmse(d_parts[i]->get_mat(rows, widths[i]), want[i], 0.0,
                    "concat_backward part " + std::to_string(i));
    }
  }
}

TEST(Concat, WorksOnBatchedTimeMajorTensors) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat a = random_mat(2 * 5, 3, seed), b = random_mat(2 * 5, 4, seed + 1);
  Guarded ga({2, 5, 3}, "a"), gb({2, 5, 4}, "b"), out({2, 5, 7}, "out");
  ga.set(a);
  gb.set(b);
  ops::concat_forward(ctx(), out, {ga, gb});
  expect_nmse(out.get_mat(10, 7), ref::concat_forward({a, b}), 0.0, "concat [B, T, C]");
  Guarded sa({2, 5, 3}, "split_a"), sb({2, 5, 4}, "split_b");
  ops::split_forward(ctx(), {sa, sb}, out);
  expect_nmse(sa.get_mat(10, 3), a, 0.0, "split a");
  expect_nmse(sb.get_mat(10, 4), b, 0.0, "split b");
}

// Bound: the map is linear, FD are exact up to rounding.
TEST(Concat, ReferenceBackwardMatchesFiniteDifferences) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const std::vector<int64_t> widths = {2, 3, 1};
  const int64_t rows = 4, width = total(widths);
  const ref::Mat g = random_mat(rows, width, seed);
  const ref::Vec x = random_vec(rows * width, seed + 1);  // all parts, one after the other
  const auto unpack = [&](const ref::Vec& v) {
    std::vector<ref::Mat> parts;
    int64_t at = 0;
    for (int64_t w : widths) {
      parts.push_back(as_mat(v.segment(at, rows * w), rows, w));
      at += rows * w;
    }
    return parts;
  };
  ref::Vec analytic(x.size());
  int64_t at = 0;
  for (const ref::Mat& d : ref::concat_backward(g, widths)) {
    analytic.segment(at, d.size()) = flat(d);
    at += d.size();
  }
  expect_gradient([&](const ref::Vec& v) { return flat(ref::concat_forward(unpack(v))).dot(flat(g)); },
                  x, analytic, 1e-6, "concat");
}

TEST(Concat, ShapeMismatchNamesTheTensor) {
  Guarded a({4, 3}, "a"), rows5({5, 2}, "b_rows"), b({4, 2}, "b"), out({4, 6}, "out_wide");
  expect_error_naming([&] { ops::concat_forward(ctx(), out, {a, rows5}); }, "b_rows");
  expect_error_naming([&] { ops::concat_forward(ctx(), out, {a, b}); }, "out_wide");
  expect_error_naming([&] { ops::concat_backward(ctx(), {a, rows5}, out); }, "b_rows");
}

}  // namespace
}  // namespace coamd::test
