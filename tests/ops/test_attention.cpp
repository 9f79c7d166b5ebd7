#include <random>

#include "op_test.h"
#include "ops/attention.h"
#include "ref/attention.h"

namespace coamd::test {
namespace {

using ops::AttentionShape;

struct Case {
  AttentionShape shape;
  std::vector<int> lengths;
  bool fused;  // q, k, v (and their gradients) as slices of one [B, L, 3*H*Dh] tensor
  float dropout_p;
};

std::string describe(const Case& c, uint64_t seed) {
  std::string s = "B=" + std::to_string(c.shape.batch) + " L=" + std::to_string(c.shape.length) +
                  " H=" + std::to_string(c.shape.heads) +
                  " Dh=" + std::to_string(c.shape.head_dim) + " fused=" + std::to_string(c.fused) +
                  " p=" + std::to_string(c.dropout_p) + " lengths=";
  for (int l : c.lengths) s += std::to_string(l) + ",";
  return s + " seed=" + std::to_string(seed);
}

// Sample 0 sees every key; the others see a random prefix (1..L), one of them none at all.
std::vector<Case> cases() {
  std::vector<Case> out;
  std::mt19937_64 rng(fresh_seed());
  for (int L : {1, 15, 17, 65})
    for (int H : {1, 2, 3})
      for (int Dh : {16, 33}) {
        const int B = H == 2 ? 1 : 3;
        std::vector<int> lengths(B, L);
        for (int b = 1; b < B; ++b) lengths[b] = 1 + int(rng() % L);
        if (B == 3 && L == 17) lengths[2] = 0;
        const bool fused = H == 3;
        const float p = Dh == 33 && L > 1 ? 0.25f : 0.0f;
        out.push_back({{B, L, H, Dh, fused ? 3 * H * Dh : 0}, lengths, fused, p});
      }
  // The model's shapes: the generator (49 tokens, 16 heads of 64, fused QKV, inference without
  // dropout) and the recognizer (query token + 196 frames, 8 heads of 64, attention dropout 0.2).
  out.push_back({{2, 49, 16, 64, 3 * 16 * 64}, {49, 30}, true, 0.0f});
  out.push_back({{2, 197, 8, 64, 0}, {197, 101}, false, 0.2f});
  return out;
}

// Token tensors of one case: dense [B, L, HD] each, or three column slices of one buffer.
class Tokens {
 public:
  Tokens(const Case& c, const std::string& name)
      : rows_(int64_t{c.shape.batch} * c.shape.length),
        hd_(int64_t{c.shape.heads} * c.shape.head_dim),
        width_(c.fused ? 3 * hd_ : hd_),
        shape_{c.shape.batch, c.shape.length, hd_} {
    for (int i = 0; i < (c.fused ? 1 : 3); ++i)
      buffers_.emplace_back(Shape{c.shape.batch, c.shape.length, width_}, name + std::to_string(i));
  }
  Tensor part(int i) const {
    const bool fused = buffers_.size() == 1;
    return buffers_[fused ? 0 : i].tensor().view(fused ? size_t(i) * hd_ : 0, shape_,
                                                 "part" + std::to_string(i));
  }
  void set(const std::vector<ref::Mat>& parts) {
    if (buffers_.size() == 3) {
      for (int i = 0; i < 3; ++i) buffers_[i].set(parts[i]);
      return;
    }
    ref::Mat all(rows_, width_);
    for (int i = 0; i < 3; ++i) all.middleCols(i * hd_, hd_) = parts[i];
    buffers_[0].set(all);
  }
  ref::Mat get(int i) const {
    if (buffers_.size() == 3) return buffers_[i].get_mat(rows_, hd_);
    return buffers_[0].get_mat(rows_, width_).middleCols(i * hd_, hd_);
  }

 private:
  int64_t rows_, hd_, width_;
  Shape shape_;
  std::vector<Guarded> buffers_;
};

TEST(Attention, ForwardAndBackwardMatchReference) {
  for (const Case& c : cases()) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(describe(c, seed));
    const AttentionShape& s = c.shape;
    const int64_t rows = int64_t{s.batch} * s.length, hd = int64_t{s.heads} * s.head_dim;
    // Scores of a few units, so the softmax is neither flat nor one-hot.
    const ref::Mat q = random_mat(rows, hd, seed, -2, 2), k = random_mat(rows, hd, seed + 1, -2, 2);
    const ref::Mat v = random_mat(rows, hd, seed + 2), g = random_mat(rows, hd, seed + 3);
    const uint64_t drop_seed = seed + 4, drop_offset = seed % 1000;
    const ref::Mat scale = ref::attention_dropout_scale(s, c.dropout_p, drop_seed, drop_offset);

    Tokens qkv(c, "qkv"), d_qkv(c, "d_qkv");
    qkv.set({q, k, v});
    Guarded out({s.batch, s.length, hd}, "out"), d_out({s.batch, s.length, hd}, "d_out"),
        probs({s.batch, s.heads, s.length, s.length}, "probs"),
        lengths({s.batch}, "lengths", DType::i32),
        workspace({int64_t(ops::attention_workspace_size(s, c.dropout_p))}, "workspace");
    lengths.set_i32(c.lengths);
    d_out.set(g);
    ops::attention_forward(ctx(), s, out, probs, workspace, qkv.part(0), qkv.part(1), qkv.part(2),
                           lengths, c.dropout_p, drop_seed, drop_offset);
    ops::attention_backward(ctx(), s, d_qkv.part(0), d_qkv.part(1), d_qkv.part(2), workspace, d_out,
                            qkv.part(0), qkv.part(1), qkv.part(2), probs, lengths, c.dropout_p,
                            drop_seed, drop_offset);

    const auto want = ref::attention_forward(s, q, k, v, c.lengths, scale);
    expect_nmse(out.get_mat(rows, hd), want.out, 1e-10, "out");
    expect_nmse(probs.get_mat(rows * s.heads, s.length), want.probs, 1e-11, "probs");
    const auto grads = ref::attention_backward(s, g, q, k, v, want.probs, scale);
    expect_nmse(d_qkv.get(0), grads.d_q, 1e-9, "d_q");
    expect_nmse(d_qkv.get(1), grads.d_k, 1e-9, "d_k");
    expect_nmse(d_qkv.get(2), grads.d_v, 1e-10, "d_v");
  }
}

TEST(Attention, ReferenceBackwardMatchesFiniteDifferences) {
  const AttentionShape s{2, 3, 2, 2};
  const std::vector<int> lengths = {3, 2};
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const ref::Mat q = random_mat(6, 4, seed), k = random_mat(6, 4, seed + 1);
  const ref::Mat v = random_mat(6, 4, seed + 2), g = random_mat(6, 4, seed + 3);
  const ref::Mat scale = ref::attention_dropout_scale(s, 0.3f, seed + 4, 0);
  const auto fwd = ref::attention_forward(s, q, k, v, lengths, scale);
  const auto grads = ref::attention_backward(s, g, q, k, v, fwd.probs, scale);
  auto loss = [&](const ref::Mat& qi, const ref::Mat& ki, const ref::Mat& vi) {
    return flat(ref::attention_forward(s, qi, ki, vi, lengths, scale).out).dot(flat(g));
  };
  expect_gradient([&](const ref::Vec& x) { return loss(as_mat(x, 6, 4), k, v); }, flat(q),
                  flat(grads.d_q), 1e-6, "d_q");
  expect_gradient([&](const ref::Vec& x) { return loss(q, as_mat(x, 6, 4), v); }, flat(k),
                  flat(grads.d_k), 1e-6, "d_k");
  expect_gradient([&](const ref::Vec& x) { return loss(q, k, as_mat(x, 6, 4)); }, flat(v),
                  flat(grads.d_v), 1e-6, "d_v");
}

TEST(Attention, WrongShapesAndSmallWorkspaceAreClearErrors) {
  const AttentionShape s{2, 5, 2, 4};
  Guarded q({2, 5, 8}, "q"), out({2, 5, 8}, "out"), probs({2, 2, 5, 5}, "probs"),
      lengths({2}, "lengths", DType::i32), small({10}, "workspace"), bad_k({2, 5, 7}, "k");
  Guarded ws({int64_t(ops::attention_workspace_size(s, 0.0f))}, "ws");
  try {
    ops::attention_forward(ctx(), s, out, probs, small, q, q, q, lengths, 0.0f, 1);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("'workspace'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ops::attention_forward(ctx(), s, out, probs, ws, q, bad_k, q, lengths, 0.0f, 1),
               Error);
  Guarded float_lengths({2}, "float lengths");
  EXPECT_THROW(ops::attention_forward(ctx(), s, out, probs, ws, q, q, q, float_lengths, 0.0f, 1),
               Error);
}

}  // namespace
}  // namespace coamd::test
