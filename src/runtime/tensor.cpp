#include "runtime/tensor.h"

#include <algorithm>
#include <atomic>
#include <sstream>

#include "runtime/context.h"
#include "runtime/error.h"

namespace coamd {
namespace {

constexpr size_t kArenaAlign = 64;      // elements: 256 bytes, a cache line multiple everywhere
constexpr size_t kParamAlign = 16;      // elements: one float16 vector

size_t align_up(size_t n, size_t a) { return (n + a - 1) / a * a; }

cl::Buffer create_buffer(Context& ctx, size_t bytes, const std::string& name) {
  if (bytes == 0) bytes = 4;  // OpenCL rejects empty buffers; a 0-element tensor still gets one
  // Checked here, not left to clCreateBuffer: its CL_INVALID_BUFFER_SIZE would say neither the
  // tensor nor the limit, and some drivers only fail at the first use of the buffer.
  if (bytes > ctx.info().max_allocation)
    fail(Status::out_of_memory,
         "tensor '" + name + "' needs " + std::to_string(bytes) + " bytes (" + std::to_string(bytes >> 20) +
             " MiB), more than the largest allocation of " + ctx.info().name + ": " +
             std::to_string(ctx.info().max_allocation) +
             " bytes (CL_DEVICE_MAX_MEM_ALLOC_SIZE, or COAMD_MAX_ALLOC_MB when lower)");
  cl_int err = CL_SUCCESS;
  cl::Buffer buffer(ctx.cl_context(), CL_MEM_READ_WRITE, bytes, nullptr, &err);
  check_cl(err, "clCreateBuffer", "tensor '" + name + "' of " + std::to_string(bytes) + " bytes");
  return buffer;
}

void check_transfer(const Tensor& t, size_t count, const char* what) {
  if (static_cast<int64_t>(count) != t.numel())
    fail(Status::invalid_argument, std::string(what) + " of tensor '" + t.name + "' " +
                                       shape_string(t.shape) + " with " + std::to_string(count) +
                                       " host elements");
}

}  // namespace

// Stamps come from one process-wide clock, so a stamp never recurs, not even for a new store
// whose buffer reuses a freed cl_mem handle. A write through a view of one entry stamps that
// entry; any other write stamps the whole buffer (flat).
struct ParamVersions {
  explicit ParamVersions(size_t entries) : entry(entries) {}
  std::atomic<uint64_t> any{0}, flat{0};
  std::vector<std::atomic<uint64_t>> entry;
};

namespace {

uint64_t next_stamp() {
  static std::atomic<uint64_t> clock{0};
  return ++clock;
}

}  // namespace

void mark_written(const Tensor& t) {
  ParamVersions* v = t.param_versions.get();
  if (v == nullptr) return;
  const uint64_t stamp = next_stamp();
  (t.param_entry >= 0 ? v->entry[static_cast<size_t>(t.param_entry)] : v->flat) = stamp;
  v->any = stamp;
}

uint64_t param_version(const Tensor& t) {
  const ParamVersions* v = t.param_versions.get();
  if (v == nullptr) return 0;
  if (t.param_entry < 0) return v->any;
  return std::max(v->entry[static_cast<size_t>(t.param_entry)].load(), v->flat.load());
}

int64_t shape_numel(const Shape& shape) {
  int64_t n = 1;
  for (auto d : shape) n *= d;
  return n;
}

std::string shape_string(const Shape& shape) {
  std::ostringstream out;
  out << "[";
  for (size_t i = 0; i < shape.size(); ++i) out << (i ? ", " : "") << shape[i];
  out << "]";
  return out.str();
}

int64_t Tensor::dim(int i) const {
  const int r = rank();
  const int k = i < 0 ? r + i : i;
  if (k < 0 || k >= r)
    fail(Status::internal, "tensor '" + name + "' " + shape_string(shape) + " has no dimension " +
                               std::to_string(i));
  return shape[k];
}

Tensor Tensor::reshaped(const Shape& new_shape) const {
  if (shape_numel(new_shape) != numel())
    fail(Status::invalid_argument, "cannot reshape tensor '" + name + "' " + shape_string(shape) +
                                       " to " + shape_string(new_shape));
  Tensor t = *this;
  t.shape = new_shape;
  return t;
}

Tensor Tensor::slice(int64_t first, int64_t count) const {
  if (shape.empty() || first < 0 || count < 0 || first + count > shape[0])
    fail(Status::invalid_argument, "slice [" + std::to_string(first) + ", " +
                                       std::to_string(first + count) + ") out of range for tensor '" +
                                       name + "' " + shape_string(shape));
  Tensor t = *this;
  t.shape[0] = count;
  t.offset += static_cast<size_t>(first * (numel() / (shape[0] ? shape[0] : 1)));
  return t;
}

Tensor Tensor::view(size_t element_offset, const Shape& new_shape,
                    const std::string& view_name) const {
  if (element_offset + shape_numel(new_shape) > static_cast<size_t>(numel()))
    fail(Status::invalid_argument, "view '" + view_name + "' " + shape_string(new_shape) + " at " +
                                       std::to_string(element_offset) + " exceeds tensor '" + name +
                                       "' " + shape_string(shape));
  Tensor t = *this;
  t.offset += element_offset;
  t.shape = new_shape;
  t.name = view_name;
  return t;
}

void require_shape(const Tensor& t, const Shape& expected, const char* op) {
  if (t.shape != expected)
    fail(Status::invalid_argument, std::string(op) + ": tensor '" + t.name + "' has shape " +
                                       shape_string(t.shape) + ", expected " +
                                       shape_string(expected));
}

Tensor make_tensor(Context& ctx, const Shape& shape, const std::string& name, DType dtype) {
  for (auto d : shape)
    if (d < 0) fail(Status::invalid_argument, "tensor '" + name + "' has negative shape " + shape_string(shape));
  Tensor t;
  t.shape = shape;
  t.dtype = dtype;
  t.name = name;
  t.buffer = create_buffer(ctx, t.bytes(), name);
  return t;
}

namespace {

template <class T>
void write_host(Context& ctx, const Tensor& t, const std::vector<T>& data) {
  check_transfer(t, data.size(), "upload");
  if (data.empty()) return;
  mark_written(t);
  check_cl(ctx.queue().enqueueWriteBuffer(t.buffer, CL_TRUE, t.offset * 4, t.bytes(), data.data()),
           "clEnqueueWriteBuffer", "tensor '" + t.name + "'");
}

template <class T>
std::vector<T> read_host(Context& ctx, const Tensor& t) {
  std::vector<T> data(static_cast<size_t>(t.numel()));
  if (data.empty()) return data;
  check_cl(ctx.queue().enqueueReadBuffer(t.buffer, CL_TRUE, t.offset * 4, t.bytes(), data.data()),
           "clEnqueueReadBuffer", "tensor '" + t.name + "'");
  return data;
}

}  // namespace

template <class T>
StagedUpload<T>::~StagedUpload() {
  for (cl::Event& e : written_)
    if (e() != nullptr) e.wait();  // errors cannot leave a destructor; the wait is all that matters
}

template <class T>
void StagedUpload<T>::operator()(Context& ctx, const Tensor& t, const std::vector<T>& data) {
  check_transfer(t, data.size(), "upload");
  if (data.empty()) return;
  cl::Event& written = written_[next_];
  if (written() != nullptr)
    check_cl(written.wait(), "clWaitForEvents", "staged upload to tensor '" + t.name + "'");
  std::vector<T>& slot = slots_[next_];
  slot = data;
  mark_written(t);
  check_cl(ctx.queue().enqueueWriteBuffer(t.buffer, CL_FALSE, t.offset * 4, t.bytes(), slot.data(),
                                          nullptr, &written),
           "clEnqueueWriteBuffer", "tensor '" + t.name + "'");
  next_ ^= 1;
}

template class StagedUpload<float>;
template class StagedUpload<int32_t>;

void upload(Context& ctx, const Tensor& t, const std::vector<float>& data) { write_host(ctx, t, data); }
void upload(Context& ctx, const Tensor& t, const std::vector<int32_t>& data) { write_host(ctx, t, data); }
std::vector<float> download(Context& ctx, const Tensor& t) { return read_host<float>(ctx, t); }
std::vector<int32_t> download_i32(Context& ctx, const Tensor& t) { return read_host<int32_t>(ctx, t); }

void fill(Context& ctx, const Tensor& t, float value) {
  if (t.numel() == 0) return;
  mark_written(t);
  check_cl(ctx.queue().enqueueFillBuffer(t.buffer, value, t.offset * 4, t.bytes()),
           "clEnqueueFillBuffer", "tensor '" + t.name + "'");
}

void copy(Context& ctx, const Tensor& dst, const Tensor& src) {
  if (dst.numel() != src.numel())
    fail(Status::invalid_argument, "copy from '" + src.name + "' " + shape_string(src.shape) +
                                       " to '" + dst.name + "' " + shape_string(dst.shape));
  if (src.numel() == 0) return;
  mark_written(dst);
  check_cl(ctx.queue().enqueueCopyBuffer(src.buffer, dst.buffer, src.offset * 4, dst.offset * 4,
                                         src.bytes()),
           "clEnqueueCopyBuffer", "'" + src.name + "' to '" + dst.name + "'");
}

Arena::Arena(Context& ctx, size_t capacity_elements, std::string name)
    : capacity_(capacity_elements), name_(std::move(name)) {
  buffer_ = create_buffer(ctx, capacity_ * 4, name_);
}

Tensor Arena::alloc(const Shape& shape, const std::string& name, DType dtype) {
  const size_t n = static_cast<size_t>(shape_numel(shape));
  const size_t start = align_up(used_, kArenaAlign);
  if (start + n > capacity_)
    fail(Status::out_of_memory, "arena '" + name_ + "' is full: tensor '" + name + "' " +
                                    shape_string(shape) + " needs " + std::to_string(n) +
                                    " elements, " + std::to_string(capacity_ - std::min(start, capacity_)) +
                                    " of " + std::to_string(capacity_) + " left");
  used_ = start + n;
  Tensor t;
  t.buffer = buffer_;
  t.offset = start;
  t.shape = shape;
  t.dtype = dtype;
  t.name = name;
  return t;
}

size_t ParamStore::add(const std::string& name, const Shape& shape) {
  if (allocated()) fail(Status::internal, "ParamStore::add('" + name + "') after allocate()");
  for (const auto& e : entries_)
    if (e.name == name) fail(Status::internal, "parameter '" + name + "' declared twice");
  const size_t offset = align_up(size_, kParamAlign);
  entries_.push_back({name, shape, offset});
  size_ = offset + static_cast<size_t>(shape_numel(shape));
  return entries_.size() - 1;
}

void ParamStore::allocate(Context& ctx) {
  size_ = align_up(size_, kParamAlign);
  // Named by their first entry, so that an allocation failure says which model's parameters.
  const std::string which = entries_.empty() ? std::string() : " from " + entries_.front().name;
  buffer_ = create_buffer(ctx, size_ * 4, "parameters" + which);
  grad_buffer_ = create_buffer(ctx, size_ * 4, "gradients" + which);
  versions_ = std::make_shared<ParamVersions>(entries_.size());
  // Padding between entries must be zero so that flat reductions (norms) ignore it.
  fill(ctx, flat_params(), 0.0f);
  zero_grads(ctx);
}

int64_t ParamStore::parameter_count() const {
  int64_t n = 0;
  for (const auto& e : entries_) n += shape_numel(e.shape);
  return n;
}

size_t ParamStore::index_of(const std::string& name) const {
  for (size_t i = 0; i < entries_.size(); ++i)
    if (entries_[i].name == name) return i;
  fail(Status::invalid_argument, "no parameter named '" + name + "'");
}

Tensor ParamStore::param(size_t index) const {
  if (!allocated()) fail(Status::internal, "ParamStore used before allocate()");
  const Entry& e = entries_.at(index);
  Tensor t;
  t.buffer = buffer_;
  t.offset = e.offset;
  t.shape = e.shape;
  t.name = e.name;
  t.param_versions = versions_;
  t.param_entry = static_cast<int>(index);
  return t;
}

Tensor ParamStore::grad(size_t index) const {
  Tensor t = param(index);
  t.buffer = grad_buffer_;
  t.name = "grad(" + t.name + ")";
  t.param_versions.reset();  // gradients are not parameters
  t.param_entry = -1;
  return t;
}

Tensor ParamStore::flat_params() const {
  Tensor t;
  t.buffer = buffer_;
  t.shape = {static_cast<int64_t>(size_)};
  t.name = "parameters";
  t.param_versions = versions_;
  return t;
}

Tensor ParamStore::flat_grads() const {
  Tensor t = flat_params();
  t.buffer = grad_buffer_;
  t.name = "gradients";
  t.param_versions.reset();
  return t;
}

void ParamStore::zero_grads(Context& ctx) { fill(ctx, flat_grads(), 0.0f); }

}  // namespace coamd
