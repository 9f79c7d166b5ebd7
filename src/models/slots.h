// Named tensor lists for the llm.c-style layers: a layer lists its parameters or activations once
// as (member, name, shape) slots, and declaring, viewing, sizing and allocating all read that list.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "runtime/tensor.h"

namespace coamd::models {

// One tensor member of struct S with its name and shape.
template <class S>
struct Slot {
  Tensor S::*member;
  const char* name;
  Shape shape;
  DType dtype = DType::f32;  // arena tensors only
};

template <class S>
void slots_declare(ParamStore& store, const std::string& prefix, const std::vector<Slot<S>>& slots) {
  for (const auto& slot : slots) store.add(prefix + slot.name, slot.shape);
}

// Views of the declared parameters (grads = false) or of their gradients (grads = true).
template <class S>
S slots_params(const ParamStore& store, const std::string& prefix,
               const std::vector<Slot<S>>& slots, bool grads) {
  S s;
  for (const auto& slot : slots) {
    const size_t index = store.index_of(prefix + slot.name);
    s.*slot.member = grads ? store.grad(index) : store.param(index);
  }
  return s;
}

// The arena's alignment (tensor.h: views aligned to 64 elements).
constexpr size_t kArenaAlign = 64;

inline size_t arena_aligned(int64_t n) {
  return (static_cast<size_t>(n) + kArenaAlign - 1) / kArenaAlign * kArenaAlign;
}

template <class S>
size_t slots_size(const std::vector<Slot<S>>& slots) {
  size_t total = 0;
  for (const auto& slot : slots) total += arena_aligned(shape_numel(slot.shape));
  return total;
}

template <class S>
S slots_alloc(Arena& arena, const std::vector<Slot<S>>& slots, const std::string& owner) {
  S s;
  for (const auto& slot : slots) s.*slot.member = arena.alloc(slot.shape, owner + " " + slot.name, slot.dtype);
  return s;
}

}  // namespace coamd::models
