#include <algorithm>
#include <vector>

#include "expect_error.h"
#include "op_test.h"
#include "ops/contrastive_loss.h"
#include "ref/contrastive_loss.h"

namespace coamd::test {
namespace {

// A float distance carries ~1e-6 relative error; an active hinge margin - d at least 5 % of the
// margin (median_margin) keeps it below ~3e-5 relative, NMSE below ~3e-9. The matched term and
// the plain differences are far better conditioned.
constexpr double kBound = 1e-8;

// A margin just above the median mismatched distance, so that about half of the hinges are
// active, with no distance within 5 % of it: no kink between float kernel and double reference,
// and no hinge that is a near-cancellation.
double median_margin(const ref::Mat& t, const ref::Mat& m, int shift) {
  const int64_t B = t.rows();
  std::vector<double> d;
  for (int i = 0; i < B; ++i) d.push_back((t.row(i) - m.row((i + shift) % B)).norm());
  std::sort(d.begin(), d.end());
  double margin = d[d.size() / 2] * 1.06;
  while (std::any_of(d.begin(), d.end(), [&](double x) { return std::abs(x - margin) < 0.05 * margin; }))
    margin *= 1.02;  // ends: above the largest distance every hinge is active and clear
  return double(float(margin));
}

TEST(ContrastiveLoss, ForwardAndBackwardMatchReference) {
  for (int rows : {2, 3, 17, 32, 65})
    for (int cols : {1, 16, 512}) {
      const uint64_t seed = fresh_seed();
      const int shift = 1 + int(seed % uint64_t(rows - 1));
      SCOPED_TRACE("rows=" + std::to_string(rows) + " cols=" + std::to_string(cols) + " shift=" +
                   std::to_string(shift) + " seed=" + std::to_string(seed));
      const ref::Mat t = random_mat(rows, cols, seed), m = random_mat(rows, cols, seed + 1);
      const double margin = median_margin(t, m, shift);
      Guarded text({rows, cols}, "text"), motion({rows, cols}, "motion"), matched({1}, "matched"),
          mismatched({1}, "mismatched"), d_text({rows, cols}, "d_text"), d_motion({rows, cols}, "d_motion");
      text.set(t);
      motion.set(m);
      ops::contrastive_loss_forward(ctx(), matched, mismatched, text, motion, shift, float(margin));
      const ref::ContrastiveLoss want = ref::contrastive_loss_forward(t, m, shift, margin);
      expect_nmse(matched.get(), ref::Vec::Constant(1, want.matched), kBound, "matched");
      expect_nmse(mismatched.get(), ref::Vec::Constant(1, want.mismatched), kBound, "mismatched");
      EXPECT_GT(want.mismatched, 0.0);  // the margin keeps some hinges active
      ops::contrastive_loss_backward(ctx(), d_text, d_motion, text, motion, shift, float(margin), 3.0f);
      const ref::ContrastiveLossGrad g = ref::contrastive_loss_backward(t, m, shift, margin, 3.0);
      expect_nmse(d_text.get_mat(rows, cols), g.d_text, kBound, "d_text");
      expect_nmse(d_motion.get_mat(rows, cols), g.d_motion, kBound, "d_motion");
    }
}

TEST(ContrastiveLoss, ReferenceBackwardMatchesFiniteDifferences) {
  const int rows = 5, cols = 3, shift = 2;
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat t = random_mat(rows, cols, seed), m = random_mat(rows, cols, seed + 1);
  const double margin = median_margin(t, m, shift);
  const ref::ContrastiveLossGrad g = ref::contrastive_loss_backward(t, m, shift, margin, 1.0);
  const auto total = [&](const ref::Mat& a, const ref::Mat& b) {
    const ref::ContrastiveLoss l = ref::contrastive_loss_forward(a, b, shift, margin);
    return l.matched + l.mismatched;
  };
  expect_gradient([&](const ref::Vec& v) { return total(as_mat(v, rows, cols), m); }, flat(t),
                  flat(g.d_text), 1e-6, "d_text");
  expect_gradient([&](const ref::Vec& v) { return total(t, as_mat(v, rows, cols)); }, flat(m),
                  flat(g.d_motion), 1e-6, "d_motion");
}

// Identical pairs far from every other row: no loss, no gradient.
TEST(ContrastiveLoss, SeparatedMatchedPairsCostNothing) {
  const int rows = 4, cols = 2;
  ref::Mat t(rows, cols);
  t << 0, 0, 10, 0, 0, 10, 10, 10;
  Guarded text({rows, cols}, "text"), motion({rows, cols}, "motion"), matched({1}, "matched"),
      mismatched({1}, "mismatched"), d_text({rows, cols}, "d_text"), d_motion({rows, cols}, "d_motion");
  text.set(t);
  motion.set(t);
  ops::contrastive_loss_forward(ctx(), matched, mismatched, text, motion, 1, 5.0f);
  ops::contrastive_loss_backward(ctx(), d_text, d_motion, text, motion, 1, 5.0f, 1.0f);
  EXPECT_EQ(matched.get()[0], 0.0);
  EXPECT_EQ(mismatched.get()[0], 0.0);
  EXPECT_EQ(d_text.get().cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(d_motion.get().cwiseAbs().maxCoeff(), 0.0);
}

TEST(ContrastiveLoss, BadArgumentsAreClearErrors) {
  Guarded text({4, 3}, "text"), motion({4, 2}, "bad_motion"), ok({4, 3}, "motion"), one({1}, "loss"),
      two({2}, "bad_loss");
  expect_error_naming([&] { ops::contrastive_loss_forward(ctx(), one, one, text, motion, 1, 1.0f); },
                      "bad_motion");
  expect_error_naming([&] { ops::contrastive_loss_forward(ctx(), two, one, text, ok, 1, 1.0f); }, "bad_loss");
  const auto expect_invalid = [&](int shift, float margin, const std::string& what) {
    try {
      ops::contrastive_loss_forward(ctx(), one, one, text, ok, shift, margin);
      ADD_FAILURE() << "expected an error about the " << what;
    } catch (const Error& e) {
      EXPECT_EQ(e.status(), Status::invalid_argument);
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  expect_invalid(4, 1.0f, "shift");
  expect_invalid(0, 1.0f, "shift");
  expect_invalid(1, 0.0f, "margin");
}

}  // namespace
}  // namespace coamd::test
