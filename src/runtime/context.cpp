#include "runtime/context.h"

#include <cstdlib>
#include <filesystem>

#include "io/atomic_file.h"
#include "runtime/kernel_sources.h"

namespace coamd {
namespace {

constexpr const char* kCommonHeader = "common.clh";

std::string build_log(const cl::Program& program, const cl::Device& device) {
  cl_int err = CL_SUCCESS;
  std::string log = program.getBuildInfo<CL_PROGRAM_BUILD_LOG>(device, &err);
  if (err != CL_SUCCESS) return "(build log unavailable: " + std::string(cl_error_name(err)) + ")";
  return log;
}

bool env_flag(const char* name) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' && std::string(v) != "0";
}

// The text of kernel file `file`: <kernel_dir>/<file> when that exists (COAMD_KERNEL_DIR, for
// editing kernels without rebuilding), else the embedded kernels/<file>; empty when neither has it.
std::string kernel_file(const std::string& kernel_dir, const std::string& file) {
  if (!kernel_dir.empty()) {
    const std::string path = kernel_dir + "/" + file;
    if (std::filesystem::is_regular_file(path)) return io::read_file(path);
  }
  const char* embedded = find_kernel_source(file);
  return embedded == nullptr ? std::string() : std::string(embedded);
}

// Replaces each `#include "x.clh"` line with kernels/x.clh (kernel_file), since an installed
// binary has no kernels/ directory for the OpenCL compiler to search. #line directives around
// each inclusion keep the build log's file names and line numbers those of the kernel files.
std::string expand_includes(const std::string& source, const std::string& label,
                            const std::string& kernel_dir, int depth) {
  if (depth > 8) fail(Status::internal, "includes nested too deeply in " + label);
  std::string out;
  size_t pos = 0;
  int line_number = 0;
  while (pos < source.size()) {
    ++line_number;
    size_t end = source.find('\n', pos);
    if (end == std::string::npos) end = source.size();
    const std::string line = source.substr(pos, end - pos);
    const std::string directive = "#include \"";
    if (line.rfind(directive, 0) == 0) {
      const size_t close = line.find('"', directive.size());
      const std::string file = line.substr(directive.size(), close - directive.size());
      const std::string included = kernel_file(kernel_dir, file);
      if (included.empty())
        fail(Status::build_error, label + ": #include \"" + file + "\" is not a kernel file");
      out += "#line 1 \"" + file + "\"\n";
      out += expand_includes(included, file, kernel_dir, depth + 1);
      out += "#line " + std::to_string(line_number + 1) + " \"" + label + "\"\n";
    } else {
      out += line;
      out += "\n";
    }
    pos = end + 1;
  }
  return out;
}

size_t round_up(size_t n, size_t multiple) { return (n + multiple - 1) / multiple * multiple; }

}  // namespace

namespace {
double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}
}  // namespace

Context::Context(const ContextOptions& options)
    : created_(std::chrono::steady_clock::now()), info_(select_device(options.device)) {
  profiling_ = options.profiling || env_flag("COAMD_PROFILE");
  if (const char* dir = std::getenv("COAMD_KERNEL_DIR")) kernel_dir_ = dir;
  cl_int err = CL_SUCCESS;
  context_ = cl::Context(info_.device, nullptr, nullptr, nullptr, &err);
  check_cl(err, "clCreateContext", "device " + info_.name);
  queue_ = cl::CommandQueue(context_, info_.device,
                            profiling_ ? CL_QUEUE_PROFILING_ENABLE : cl_command_queue_properties{0},
                            &err);
  check_cl(err, "clCreateCommandQueue", "device " + info_.name);
  // No fast-math: results are checked against double references at tight bounds.
  build_options_ = "-cl-std=CL1.2";
  startup_.context_seconds = seconds_since(created_);
}

Context::~Context() {
  // Errors cannot propagate from a destructor; pending work is simply drained.
  if (queue_() != nullptr) queue_.finish();
}

cl::Program Context::build_program(const std::string& label, const std::string& source) {
  const std::string text = expand_includes("#include \"" + std::string(kCommonHeader) + "\"\n", label, kernel_dir_, 0) +
                           "#line 1 \"" + label + "\"\n" + expand_includes(source, label, kernel_dir_, 0);
  cl_int err = CL_SUCCESS;
  cl::Program program(context_, text, false, &err);
  check_cl(err, "clCreateProgramWithSource", "program " + label);
  const auto build_start = std::chrono::steady_clock::now();
  err = program.build(std::vector<cl::Device>{info_.device}, build_options_.c_str());
  startup_.build_seconds += seconds_since(build_start);
  ++startup_.programs_built;
  if (err != CL_SUCCESS) {
    fail(err == CL_BUILD_PROGRAM_FAILURE ? Status::build_error : Status::opencl_error,
         "clBuildProgram failed with " + std::string(cl_error_name(err)) + " for program '" +
             label + "' on " + info_.name + ". Build log:\n" + build_log(program, info_.device));
  }
  return program;
}

cl::Kernel& Context::kernel(const std::string& program_name, const std::string& name) {
  const std::string key = program_name + "." + name;
  auto found = kernels_.find(key);
  if (found != kernels_.end()) return found->second;

  auto program = programs_.find(program_name);
  if (program == programs_.end()) {
    const std::string file = program_name + ".cl";
    const std::string source = kernel_file(kernel_dir_, file);
    if (source.empty()) fail(Status::internal, "no kernel file kernels/" + file);
    try {
      program = programs_.emplace(program_name, build_program(file, source)).first;
    } catch (const Error& e) {
      const bool replaced = !kernel_dir_.empty() && std::filesystem::exists(kernel_dir_ + "/" + file);
      fail(e.status(), "kernel " + name + " of " +
                           (replaced ? kernel_dir_ + "/" + file + " (COAMD_KERNEL_DIR)" : "kernels/" + file) +
                           ": " + e.what());
    }
  }
  cl_int err = CL_SUCCESS;
  cl::Kernel k(program->second, name.c_str(), &err);
  check_cl(err, "clCreateKernel", "kernel " + name + " of kernels/" + program_name + ".cl");
  size_t max_local = k.getWorkGroupInfo<CL_KERNEL_WORK_GROUP_SIZE>(info_.device, &err);
  check_cl(err, "clGetKernelWorkGroupInfo", key);
  kernel_max_local_[key] = max_local;
  return kernels_.emplace(key, std::move(k)).first->second;
}

void Context::set_arg(cl::Kernel& k, cl_uint& index, const std::string& kernel_name,
                      const Tensor& t) {
  if (t.empty())
    fail(Status::internal, kernel_name + ": tensor '" + t.name + "' has no buffer");
  mark_written(t);  // the kernel may write it (tensor.h: the packed-weight cache's invariant)
  check_cl(k.setArg(index, t.buffer), "clSetKernelArg",
           kernel_name + " argument " + std::to_string(index) + " (tensor " + t.name + ")");
  ++index;
  const cl_ulong offset = t.offset;
  check_cl(k.setArg(index, offset), "clSetKernelArg",
           kernel_name + " argument " + std::to_string(index) + " (offset of " + t.name + ")");
  ++index;
}

void Context::enqueue(cl::Kernel& k, const std::string& label, const Range& range) {
  size_t max_local = kernel_max_local_.count(label) ? kernel_max_local_[label]
                                                    : info_.max_work_group_size;
  if (max_local == 0) max_local = 1;
  size_t local[2] = {range.local[0], range.local[1]};
  size_t global[2] = {range.global[0], range.global[1]};
  if (range.dims == 1) {
    // 64 keeps PoCL's work-group loops short and fills GPU wavefronts.
    if (local[0] == 0) local[0] = 64;
    if (local[0] > max_local) local[0] = max_local;
    if (global[0] < local[0]) local[0] = global[0] == 0 ? 1 : global[0];
    global[0] = round_up(global[0] == 0 ? 1 : global[0], local[0]);
  } else {
    // Groups along the contiguous first dimension only: 2-D groups (16 x 4) ran 3-5x slower on
    // PoCL for the (column, row) grids the ops use.
    if (local[0] == 0) local[0] = 64;
    if (local[1] == 0) local[1] = 1;
    while (local[0] * local[1] > max_local) (local[0] > 1 ? local[0] : local[1]) /= 2;
    for (int d = 0; d < 2; ++d) {
      if (global[d] < local[d]) local[d] = global[d] == 0 ? 1 : global[d];
      global[d] = round_up(global[d] == 0 ? 1 : global[d], local[d]);
    }
  }
  const cl::NDRange g = range.dims == 1 ? cl::NDRange(global[0]) : cl::NDRange(global[0], global[1]);
  const cl::NDRange l = range.dims == 1 ? cl::NDRange(local[0]) : cl::NDRange(local[0], local[1]);
  cl::Event event;
  cl_int err = queue_.enqueueNDRangeKernel(k, cl::NullRange, g, l, nullptr,
                                           profiling_ ? &event : nullptr);
  check_cl(err, "clEnqueueNDRangeKernel",
           label + " global " + std::to_string(global[0]) + "x" + std::to_string(global[1]) +
               " local " + std::to_string(local[0]) + "x" + std::to_string(local[1]));
  if (launch_count_++ == 0) startup_.first_launch_seconds = seconds_since(created_);
  if (profiling_) record_event(label, event);
}

void Context::finish() { check_cl(queue_.finish(), "clFinish", "device " + info_.name); }

void Context::record_event(const std::string& label, const cl::Event& event) {
  events_.emplace_back(label, event);
}

std::vector<KernelTiming> Context::take_timings() {
  finish();
  std::vector<KernelTiming> timings;
  timings.reserve(events_.size());
  for (auto& [label, event] : events_) {
    cl_ulong start = 0, end = 0;
    check_cl(event.getProfilingInfo(CL_PROFILING_COMMAND_START, &start),
             "clGetEventProfilingInfo", label);
    check_cl(event.getProfilingInfo(CL_PROFILING_COMMAND_END, &end), "clGetEventProfilingInfo",
             label);
    timings.push_back({label, static_cast<double>(end - start) * 1e-6});
  }
  events_.clear();
  return timings;
}

}  // namespace coamd
