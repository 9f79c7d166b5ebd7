// Tensors are views into device buffers: a buffer, an element offset and a row-major shape.
// Kernels take every tensor as (buffer, offset) so views of one allocation (arenas, the flat
// parameter store) need no sub-buffers and no alignment.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "runtime/opencl.h"

namespace coamd {

class Context;

using Shape = std::vector<int64_t>;

struct ParamVersions;  // write stamps of one ParamStore's parameters (tensor.cpp)

enum class DType { f32, i32 };  // both 4 bytes

int64_t shape_numel(const Shape& shape);
std::string shape_string(const Shape& shape);  // "[2, 3, 4]"

struct Tensor {
  cl::Buffer buffer;
  size_t offset = 0;  // in elements
  Shape shape;
  DType dtype = DType::f32;
  std::string name;
  // Set on views of a ParamStore's parameters, null elsewhere: the GEMM caches packed weights by
  // version (param_version), and every write marks them stale (mark_written).
  std::shared_ptr<ParamVersions> param_versions;
  int param_entry = -1;  // the ParamStore entry this view lies in; -1: anywhere in the buffer

  int64_t numel() const { return shape_numel(shape); }
  size_t bytes() const { return static_cast<size_t>(numel()) * 4; }
  int rank() const { return static_cast<int>(shape.size()); }
  int64_t dim(int i) const;  // negative i counts from the end
  bool empty() const { return buffer() == nullptr; }

  // The same memory under another shape of equal size.
  Tensor reshaped(const Shape& new_shape) const;
  // `count` consecutive slices along the first dimension, starting at `first`.
  Tensor slice(int64_t first, int64_t count) const;
  // A view of `new_shape` elements at `element_offset` from this tensor's start.
  Tensor view(size_t element_offset, const Shape& new_shape, const std::string& view_name) const;
};

// Invariant of the packed-weight cache (gemm_cpu): every write to parameter memory changes the
// version of the tensors that see it. upload, StagedUpload, fill and copy mark their destination,
// Context::launch marks every tensor it passes to a kernel (a kernel may write any argument), and
// the CLBlast GEMM marks C; code that writes a parameter's buffer by other means (raw OpenCL
// calls, a Tensor rebuilt from the bare buffer) must call mark_written itself.
void mark_written(const Tensor& t);  // no-op for tensors that are not parameters
// A stamp unique in the process to the parameter values t sees, changed by any write to them;
// 0 for tensors that are not parameters.
uint64_t param_version(const Tensor& t);

// Throws Status::invalid_argument naming both tensors unless the shapes are equal.
void require_shape(const Tensor& t, const Shape& expected, const char* op);

// A fresh device buffer for one tensor (uninitialised).
Tensor make_tensor(Context& ctx, const Shape& shape, const std::string& name, DType dtype = DType::f32);

// Blocking host<->device copies; the size must equal the tensor's numel.
void upload(Context& ctx, const Tensor& t, const std::vector<float>& data);
void upload(Context& ctx, const Tensor& t, const std::vector<int32_t>& data);
std::vector<float> download(Context& ctx, const Tensor& t);
std::vector<int32_t> download_i32(Context& ctx, const Tensor& t);
// Uploads that do not wait for the device: the data is copied into one of two host slots, used
// in turn, and written without blocking; a slot is refilled only once its previous write has
// completed. A training step thus hands over its batch without draining the queue (issue 5).
// One StagedUpload per destination stream (its slots alternate between consecutive calls).
template <class T>
class StagedUpload {
 public:
  StagedUpload() = default;
  StagedUpload(const StagedUpload&) = delete;
  StagedUpload& operator=(const StagedUpload&) = delete;
  ~StagedUpload();  // waits for pending writes: their host slots die with this object
  void operator()(Context& ctx, const Tensor& t, const std::vector<T>& data);

 private:
  std::vector<T> slots_[2];
  cl::Event written_[2];
  int next_ = 0;
};

// Non-blocking fill of every element with a 32-bit pattern.
void fill(Context& ctx, const Tensor& t, float value);
// Device-side copy, non-blocking; shapes must have equal numel.
void copy(Context& ctx, const Tensor& dst, const Tensor& src);

// Bump allocator over one device buffer for activations: alloc() hands out views aligned to
// 64 elements; reset() frees everything at once.
class Arena {
 public:
  Arena(Context& ctx, size_t capacity_elements, std::string name);
  Tensor alloc(const Shape& shape, const std::string& name, DType dtype = DType::f32);
  void reset() { used_ = 0; }
  size_t used() const { return used_; }
  size_t capacity() const { return capacity_; }

 private:
  cl::Buffer buffer_;
  size_t capacity_ = 0;
  size_t used_ = 0;
  std::string name_;
};

// llm.c-style flat storage: every parameter of a model lives in one buffer, and its gradient,
// at the same offset, in a second one, so the optimizer and gradient clipping are single passes.
// Declare every tensor with add(), then allocate() once.
class ParamStore {
 public:
  struct Entry {
    std::string name;
    Shape shape;
    size_t offset;  // in elements, aligned to 16
  };

  // Returns the index of the new entry.
  size_t add(const std::string& name, const Shape& shape);
  void allocate(Context& ctx);
  bool allocated() const { return buffer_() != nullptr; }

  const std::vector<Entry>& entries() const { return entries_; }
  size_t size() const { return size_; }  // elements in the flat buffer, padding included
  int64_t parameter_count() const;       // elements excluding padding
  size_t index_of(const std::string& name) const;  // throws if unknown

  Tensor param(size_t index) const;
  Tensor grad(size_t index) const;
  Tensor param(const std::string& name) const { return param(index_of(name)); }
  Tensor grad(const std::string& name) const { return grad(index_of(name)); }
  Tensor flat_params() const;
  Tensor flat_grads() const;
  void zero_grads(Context& ctx);

 private:
  std::vector<Entry> entries_;
  size_t size_ = 0;
  cl::Buffer buffer_;
  cl::Buffer grad_buffer_;
  std::shared_ptr<ParamVersions> versions_;  // shared by copies of the store, like the buffers
};

}  // namespace coamd
