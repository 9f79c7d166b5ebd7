#include "ops/attention.h"

#include <cmath>
#include <initializer_list>
#include <string>

#include "blas/gemm.h"
#include "ops/check.h"
#include "ops/dropout.h"
#include "ops/softmax.h"

namespace coamd::ops {
namespace {

// Sizes in elements, checked against the kernels' 32-bit indexing.
struct Sizes {
  int B, L, H, Dh, HD, stride;
  size_t tokens;  // B*L*H*Dh: one head-major copy of q, k, v or a gradient
  size_t scores;  // B*H*L*L
  size_t head;    // L*Dh: stride between the head-major matrices
  size_t square;  // L*L
  float scale;    // 1/sqrt(Dh) of the scores
};

Sizes sizes_of(const char* op, const AttentionShape& s) {
  require(s.batch > 0 && s.length > 0 && s.heads > 0 && s.head_dim > 0,
          std::string(op) + ": batch, length, heads and head_dim must be positive");
  Sizes z{};
  z.B = s.batch, z.L = s.length, z.H = s.heads, z.Dh = s.head_dim;
  z.HD = checked_int(op, int64_t{s.heads} * s.head_dim);
  z.stride = checked_int(op, s.qkv_stride == 0 ? z.HD : s.qkv_stride);
  z.tokens = static_cast<size_t>(checked_int(op, int64_t{z.B} * z.L * z.HD));
  z.scores = static_cast<size_t>(checked_int(op, int64_t{z.B} * z.H * z.L * z.L));
  z.head = static_cast<size_t>(z.L) * z.Dh;
  z.square = static_cast<size_t>(z.L) * z.L;
  z.scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(z.Dh)));
  return z;
}

void check_common(const char* op, const Sizes& z, const Tensor& probs, const Tensor& lengths,
                  float dropout_p) {
  require_shape(probs, {z.B, z.H, z.L, z.L}, op);
  require(lengths.dtype == DType::i32,
          std::string(op) + ": lengths '" + lengths.name + "' must be int32");
  require_shape(lengths, {z.B}, op);
  require(dropout_p >= 0.0f && dropout_p < 1.0f,
          std::string(op) + ": dropout_p = " + std::to_string(dropout_p) + " is outside [0, 1)");
}

// q, k, v (and their gradients) are [B, L, H*Dh] views whose rows are `stride` apart.
void check_qkv(const char* op, const Sizes& z, std::initializer_list<const Tensor*> ts) {
  for (const Tensor* t : ts) {
    require_shape(*t, {z.B, z.L, z.HD}, op);
    require_strided_rows(op, *t, int64_t{z.B} * z.L, z.HD, z.stride);
  }
}

void check_workspace(const char* op, const Tensor& ws, size_t need) {
  require(!ws.empty() && static_cast<size_t>(ws.numel()) >= need,
          std::string(op) + ": workspace '" + ws.name + "' " + shape_string(ws.shape) +
              " is smaller than the " + std::to_string(need) + " floats it needs");
}

Tensor slot(const Tensor& ws, size_t at, size_t count, const char* name) {
  return ws.view(at, {static_cast<int64_t>(count)}, name);
}

// One work-item per (batch, head, token) row of Dh floats.
void split_heads(Context& ctx, const Sizes& z, const Tensor& out, const Tensor& in, int stride) {
  ctx.launch("attention", "attention_split_heads", Range::linear(z.tokens / z.Dh), out, in, z.B,
             z.L, z.H, z.Dh, stride);
}

void merge_heads(Context& ctx, const Sizes& z, const Tensor& out, const Tensor& in, int stride) {
  ctx.launch("attention", "attention_merge_heads", Range::linear(z.tokens / z.Dh), out, in, z.B,
             z.L, z.H, z.Dh, stride);
}

// C_i = alpha op(A_i) op(B_i) for every (batch, head) pair i; op(A) is rows x inner.
void per_head(Context& ctx, const Sizes& z, Trans ta, Trans tb, size_t rows, size_t cols,
              size_t inner, float alpha, const Tensor& a, size_t stride_a, const Tensor& b,
              size_t stride_b, const Tensor& c, size_t stride_c) {
  gemm_strided_batched(ctx, dense_gemm(ta, tb, rows, cols, inner), alpha, a, stride_a, b, stride_b,
                       0.0f, c, stride_c, static_cast<size_t>(z.B) * z.H);
}

}  // namespace

size_t attention_workspace_size(const AttentionShape& shape, float dropout_p) {
  const Sizes z = sizes_of("attention_workspace_size", shape);
  return 5 * z.tokens + z.scores * (dropout_p > 0.0f ? 2 : 1);
}

void attention_forward(Context& ctx, const AttentionShape& shape, const Tensor& out,
                       const Tensor& probs, const Tensor& workspace, const Tensor& q,
                       const Tensor& k, const Tensor& v, const Tensor& lengths, float dropout_p,
                       uint64_t seed, uint64_t offset) {
  const char* op = "attention_forward";
  const Sizes z = sizes_of(op, shape);
  check_common(op, z, probs, lengths, dropout_p);
  check_qkv(op, z, {&q, &k, &v});
  require_shape(out, {z.B, z.L, z.HD}, op);
  const bool dropout = dropout_p > 0.0f;
  check_workspace(op, workspace, 3 * z.tokens + (dropout ? z.scores : 0));

  const Tensor qh = slot(workspace, 0, z.tokens, "attention q heads");
  const Tensor kh = slot(workspace, z.tokens, z.tokens, "attention k heads");
  const Tensor vh = slot(workspace, 2 * z.tokens, z.tokens, "attention v heads");
  split_heads(ctx, z, qh, q, z.stride);
  split_heads(ctx, z, kh, k, z.stride);
  split_heads(ctx, z, vh, v, z.stride);

  per_head(ctx, z, Trans::no, Trans::yes, z.L, z.L, z.Dh, z.scale, qh, z.head, kh, z.head, probs,
           z.square);
  softmax_masked_forward(ctx, probs, probs, lengths, z.L, z.H * z.L);

  Tensor kept = probs;
  if (dropout) {
    kept = slot(workspace, 3 * z.tokens, z.scores, "attention dropped probs");
    dropout_forward(ctx, kept, probs, dropout_p, seed, offset);
  }
  // The output heads reuse q's slot: q is no longer needed.
  per_head(ctx, z, Trans::no, Trans::no, z.L, z.Dh, z.L, 1.0f, kept, z.square, vh, z.head, qh,
           z.head);
  merge_heads(ctx, z, out, qh, z.HD);
}

void attention_backward(Context& ctx, const AttentionShape& shape, const Tensor& d_q,
                        const Tensor& d_k, const Tensor& d_v, const Tensor& workspace,
                        const Tensor& d_out, const Tensor& q, const Tensor& k, const Tensor& v,
                        const Tensor& probs, const Tensor& lengths, float dropout_p, uint64_t seed,
                        uint64_t offset) {
  const char* op = "attention_backward";
  const Sizes z = sizes_of(op, shape);
  check_common(op, z, probs, lengths, dropout_p);
  check_qkv(op, z, {&q, &k, &v, &d_q, &d_k, &d_v});
  require_shape(d_out, {z.B, z.L, z.HD}, op);
  const bool dropout = dropout_p > 0.0f;
  check_workspace(op, workspace, attention_workspace_size(shape, dropout_p));

  const Tensor qh = slot(workspace, 0, z.tokens, "attention q heads");
  const Tensor kh = slot(workspace, z.tokens, z.tokens, "attention k heads");
  const Tensor vh = slot(workspace, 2 * z.tokens, z.tokens, "attention v heads");
  const Tensor doh = slot(workspace, 3 * z.tokens, z.tokens, "attention d_out heads");
  const Tensor grad = slot(workspace, 4 * z.tokens, z.tokens, "attention gradient heads");
  const Tensor d_scores = slot(workspace, 5 * z.tokens, z.scores, "attention d_scores");
  split_heads(ctx, z, qh, q, z.stride);
  split_heads(ctx, z, kh, k, z.stride);
  split_heads(ctx, z, vh, v, z.stride);
  split_heads(ctx, z, doh, d_out, z.HD);

  Tensor kept = probs;
  if (dropout) {
    kept = slot(workspace, 5 * z.tokens + z.scores, z.scores, "attention dropped probs");
    dropout_forward(ctx, kept, probs, dropout_p, seed, offset);
  }
  // d_v = P'^T d_out.
  per_head(ctx, z, Trans::yes, Trans::no, z.L, z.Dh, z.L, 1.0f, kept, z.square, doh, z.head, grad,
           z.head);
  merge_heads(ctx, z, d_v, grad, z.stride);

  // d_scores = softmax'(d_out v^T through the dropout); the 1/sqrt(Dh) of the scores goes into
  // the GEMMs below.
  per_head(ctx, z, Trans::no, Trans::yes, z.L, z.L, z.Dh, 1.0f, doh, z.head, vh, z.head, d_scores,
           z.square);
  if (dropout)
    softmax_dropout_backward(ctx, d_scores, d_scores, probs, kept, z.L);
  else
    softmax_backward(ctx, d_scores, d_scores, probs, z.L);

  per_head(ctx, z, Trans::no, Trans::no, z.L, z.Dh, z.L, z.scale, d_scores, z.square, kh, z.head,
           grad, z.head);
  merge_heads(ctx, z, d_q, grad, z.stride);
  per_head(ctx, z, Trans::yes, Trans::no, z.L, z.Dh, z.L, z.scale, d_scores, z.square, qh, z.head,
           grad, z.head);
  merge_heads(ctx, z, d_k, grad, z.stride);
}

}  // namespace coamd::ops
