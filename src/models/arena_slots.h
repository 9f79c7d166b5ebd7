// Lists of named tensors for the llm.c-style models: a struct of Tensor members (parameters,
// activations, scratch) is described once as slots (member, name, shape), so declaring, sizing
// and allocating read the same list.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "runtime/tensor.h"

namespace coamd::models {

// A parameter of a struct P: "<prefix><name>" in a ParamStore.
template <class P>
struct ParamSlot {
  Tensor P::*member;
  std::string name;
  Shape shape;
};

template <class P>
void slots_declare(ParamStore& store, const std::string& prefix, const std::vector<ParamSlot<P>>& slots) {
  for (const auto& slot : slots) store.add(prefix + slot.name, slot.shape);
}

// Views of the declared parameters (grads = false) or of their gradients (grads = true).
template <class P>
P slots_params(const ParamStore& store, const std::string& prefix,
               const std::vector<ParamSlot<P>>& slots, bool grads) {
  P p;
  for (const auto& slot : slots) {
    const size_t index = store.index_of(prefix + slot.name);
    p.*slot.member = grads ? store.grad(index) : store.param(index);
  }
  return p;
}

// An arena tensor of a struct S.
template <class S>
struct ArenaSlot {
  Tensor S::*member;
  std::string name;
  Shape shape;
};

// The arena's alignment (tensor.h: views aligned to 64 elements).
constexpr size_t kArenaSlotAlign = 64;

template <class S>
size_t slots_size(const std::vector<ArenaSlot<S>>& slots) {
  size_t total = 0;
  for (const auto& slot : slots)
    total += (static_cast<size_t>(shape_numel(slot.shape)) + kArenaSlotAlign - 1) /
             kArenaSlotAlign * kArenaSlotAlign;
  return total;
}

// `owner` prefixes the tensor names (errors and traces name them).
template <class S>
S slots_alloc(Arena& arena, const std::vector<ArenaSlot<S>>& slots, const std::string& owner) {
  S s;
  for (const auto& slot : slots) s.*slot.member = arena.alloc(slot.shape, owner + " " + slot.name);
  return s;
}

}  // namespace coamd::models
