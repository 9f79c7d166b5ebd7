// Test helper shared by the modulate and layernorm tests: adaLN conditioning laid out as the
// model does.
#pragma once

#include <string>
#include <vector>

#include "op_test.h"

namespace coamd::test {

// Conditioning as the model lays it out: k chunks of [B, C] side by side in one [B, k*C] tensor
// (read with cond_stride = k*C), or one dense [B, C] tensor per chunk (cond_stride = 0).
class Conditioning {
 public:
  Conditioning(int B, int C, int chunks, bool fused)
      : B_(B),
        C_(C),
        chunks_(chunks),
        fused_(fused),
        buffer_({B, fused ? chunks * C : C * chunks}, "adaln") {}
  int64_t stride() const { return fused_ ? int64_t{chunks_} * C_ : 0; }
  Tensor chunk(int i) const {
    // Dense layout: chunk i is rows [i*B, (i+1)*B) of a [chunks*B, C] block.
    const size_t at = fused_ ? size_t(i) * C_ : size_t(i) * B_ * C_;
    return buffer_.tensor().view(at, {B_, C_}, "chunk" + std::to_string(i));
  }
  // Writes chunks 0 .. values.size()-1; the others keep what they held (the poison, NaN).
  void set(const std::vector<ref::Mat>& values) {
    ref::Vec v = buffer_.get();
    for (size_t i = 0; i < values.size(); ++i)
      for (int b = 0; b < B_; ++b)
        for (int c = 0; c < C_; ++c) v[index(int(i), b, c)] = values[i](b, c);
    buffer_.set(v);
  }
  // Chunk i as written by the device; untouched chunks read back as the poison (NaN).
  ref::Mat get(int i) const {
    const ref::Vec v = buffer_.get();
    ref::Mat out(B_, C_);
    for (int b = 0; b < B_; ++b)
      for (int c = 0; c < C_; ++c) out(b, c) = v[index(i, b, c)];
    return out;
  }

 private:
  int64_t index(int i, int b, int c) const {
    return fused_ ? (int64_t{b} * chunks_ + i) * C_ + c : (int64_t{i} * B_ + b) * C_ + c;
  }
  int B_, C_, chunks_;
  bool fused_;
  Guarded buffer_;
};

}  // namespace coamd::test
