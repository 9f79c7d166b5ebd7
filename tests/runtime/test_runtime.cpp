// Runtime: device discovery and selection, program builds, tensors, arenas, the parameter store.
#include <algorithm>
#include <cstdlib>

#include "io/atomic_file.h"
#include "op_test.h"
#include "ops/elementwise.h"
#include "runtime/context.h"
#include "runtime/kernel_sources.h"
#include "scratch.h"

namespace coamd::test {
namespace {

template <class F>
Error expect_error(F&& f, Status status) {
  try {
    f();
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), status) << e.what();
    return e;
  }
  ADD_FAILURE() << "expected an error with status " << status_name(status);
  return Error(Status::ok, "");
}

TEST(Devices, ListsAtLeastOneDeviceWithItsProperties) {
  const auto devices = list_devices();
  ASSERT_FALSE(devices.empty());
  for (size_t i = 0; i < devices.size(); ++i) {
    EXPECT_EQ(devices[i].index, static_cast<int>(i));
    EXPECT_FALSE(devices[i].name.empty());
    EXPECT_GT(devices[i].compute_units, 0u);
    EXPECT_GT(devices[i].global_memory, 0u);
    EXPECT_NE(devices[i].opencl_c_version.find("OpenCL C"), std::string::npos);
  }
  EXPECT_NE(describe_devices(devices).find(devices[0].name), std::string::npos);
}

TEST(Devices, SelectsByIndexAndByNameSubstring) {
  const auto devices = list_devices();
  EXPECT_EQ(select_device("0").name, devices[0].name);
  const std::string part = devices[0].name.substr(0, std::min<size_t>(6, devices[0].name.size()));
  EXPECT_EQ(select_device(part).index, devices[0].index);
}

TEST(Devices, UnknownDeviceListsWhatExists) {
  const auto devices = list_devices();
  Error e = expect_error([] { select_device("no-such-device-xyz"); }, Status::device_not_found);
  EXPECT_NE(std::string(e.what()).find("no-such-device-xyz"), std::string::npos);
  EXPECT_NE(std::string(e.what()).find(devices[0].name), std::string::npos) << e.what();
  expect_error([&] { select_device(std::to_string(devices.size())); }, Status::device_not_found);
}

TEST(Programs, EveryEmbeddedKernelFileBuilds) {
  int files = 0;
  for (auto* s = kernel_sources_begin(); s != kernel_sources_end(); ++s) {
    const std::string file = s->file;
    if (file.size() < 3 || file.substr(file.size() - 3) != ".cl") continue;
    SCOPED_TRACE(file);
    EXPECT_NO_THROW(ctx().build_program(file, s->text));
    ++files;
  }
  EXPECT_GT(files, 0);
}

TEST(Programs, SyntaxErrorCarriesTheBuildLog) {
  Error e = expect_error(
      [] { ctx().build_program("broken.cl", "__kernel void broken(__global float* x) { x[0] = ; }"); },
      Status::build_error);
  const std::string message = e.what();
  EXPECT_NE(message.find("broken.cl"), std::string::npos) << message;
  EXPECT_NE(message.find("Build log"), std::string::npos) << message;
  EXPECT_NE(message.find("error"), std::string::npos) << message;
}

// Sets an environment variable for one scope (contexts read COAMD_KERNEL_DIR and
// COAMD_MAX_ALLOC_MB when made).
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) { ::setenv(name, value.c_str(), 1); }
  ~ScopedEnv() { ::unsetenv(name_); }

 private:
  const char* name_;
};

int line_count(const std::string& text) { return static_cast<int>(std::count(text.begin(), text.end(), '\n')); }

TEST(Programs, KernelDirReplacesAnEmbeddedFile) {
  ScratchDir dir("kernel-dir");
  io::write_file_atomic((dir.path() / "activation.cl").string(),
                        std::string(find_kernel_source("activation.cl")) +
                            "\n__kernel void kernel_dir_probe(__global float* x) { x[0] = 1.0f; }\n");
  ScopedEnv env("COAMD_KERNEL_DIR", dir.path().string());
  Context replaced;
  EXPECT_NO_THROW(replaced.kernel("activation", "kernel_dir_probe"));
  EXPECT_NO_THROW(replaced.kernel("activation", "relu_forward"));
  EXPECT_NO_THROW(replaced.kernel("layernorm", "layernorm_forward"));  // not in the directory: embedded
  expect_error([] { ctx().kernel("activation", "kernel_dir_probe"); }, Status::opencl_error);
}

// A kernel file that fails to compile, as someone editing kernels meets it: the error names the
// kernel asked for, the file, the OpenCL error, and carries the compiler's log with the file's own
// line numbers (kernels/ files and the headers they include).
TEST(Programs, BrokenKernelFileIsABuildErrorWithFileKernelAndLog) {
  ScratchDir dir("kernel-dir-broken");
  const std::string original = find_kernel_source("activation.cl");
  io::write_file_atomic((dir.path() / "activation.cl").string(),
                        original + "__kernel void broken(__global float* x) { x[0] = undeclared_name; }\n");
  ScopedEnv env("COAMD_KERNEL_DIR", dir.path().string());
  Context replaced;
  Error e = expect_error([&] { replaced.kernel("activation", "relu_forward"); }, Status::build_error);
  const std::string message = e.what();
  for (const std::string& part :
       {std::string("kernel relu_forward of ") + (dir.path() / "activation.cl").string() + " (COAMD_KERNEL_DIR)",
        std::string("CL_BUILD_PROGRAM_FAILURE"), std::string("Build log"),
        "activation.cl:" + std::to_string(line_count(original) + 1) + ":", std::string("undeclared_name")})
    EXPECT_NE(message.find(part), std::string::npos) << "no '" << part << "' in: " << message;
  // The context stays usable for the programs that build.
  EXPECT_NO_THROW(replaced.kernel("layernorm", "layernorm_forward"));
}

TEST(Programs, BrokenHeaderIsNamedWithItsLineInTheBuildLog) {
  ScratchDir dir("kernel-dir-header");
  const std::string original = find_kernel_source("common.clh");
  io::write_file_atomic((dir.path() / "common.clh").string(), original + "#error a broken common header\n");
  ScopedEnv env("COAMD_KERNEL_DIR", dir.path().string());
  Context replaced;
  Error e = expect_error([&] { replaced.kernel("layernorm", "layernorm_forward"); }, Status::build_error);
  const std::string message = e.what();
  EXPECT_NE(message.find("kernel layernorm_forward of kernels/layernorm.cl"), std::string::npos) << message;
  EXPECT_NE(message.find("common.clh:" + std::to_string(line_count(original) + 1) + ":"), std::string::npos)
      << message;
  EXPECT_NE(message.find("a broken common header"), std::string::npos) << message;
}

TEST(Programs, UnknownKernelNameIsAnError) {
  expect_error([] { ctx().kernel("activation", "no_such_kernel"); }, Status::opencl_error);
}

TEST(Errors, OpenCLCodesHaveNames) {
  EXPECT_STREQ(cl_error_name(CL_OUT_OF_RESOURCES), "CL_OUT_OF_RESOURCES");
  EXPECT_STREQ(cl_error_name(CL_INVALID_KERNEL_ARGS), "CL_INVALID_KERNEL_ARGS");
  Error e = expect_error([] { check_cl(CL_MEM_OBJECT_ALLOCATION_FAILURE, "clCreateBuffer", "x"); },
                         Status::out_of_memory);
  EXPECT_NE(std::string(e.what()).find("CL_MEM_OBJECT_ALLOCATION_FAILURE"), std::string::npos);
}

TEST(Tensors, UploadDownloadRoundTripsAtAnOffset) {
  Tensor whole = make_tensor(ctx(), {100}, "whole");
  fill(ctx(), whole, -1.0f);
  Tensor part = whole.view(37, {2, 5}, "part");
  std::vector<float> values(10);
  for (int i = 0; i < 10; ++i) values[i] = static_cast<float>(i) * 0.5f;
  upload(ctx(), part, values);
  EXPECT_EQ(download(ctx(), part), values);
  auto all = download(ctx(), whole);
  EXPECT_EQ(all[36], -1.0f);
  EXPECT_EQ(all[37], 0.0f);
  EXPECT_EQ(all[47], -1.0f);
  EXPECT_EQ(part.slice(1, 1).offset, 42u);
}

TEST(Tensors, ShapeErrorsNameTheTensor) {
  Tensor t = make_tensor(ctx(), {4, 4}, "weights");
  Error e = expect_error([&] { t.reshaped({5, 3}); }, Status::invalid_argument);
  EXPECT_NE(std::string(e.what()).find("weights"), std::string::npos);
  expect_error([&] { upload(ctx(), t, std::vector<float>(3)); }, Status::invalid_argument);
  expect_error([&] { require_shape(t, {4, 5}, "linear"); }, Status::invalid_argument);
  expect_error([&] { t.slice(3, 2); }, Status::invalid_argument);
}

TEST(Tensors, HugeAllocationIsOutOfMemoryNotACrash) {
  const int64_t too_many = static_cast<int64_t>(ctx().info().max_allocation / 4) + 1024;
  Error e = expect_error([&] { make_tensor(ctx(), {too_many}, "huge"); }, Status::out_of_memory);
  EXPECT_NE(std::string(e.what()).find("tensor 'huge'"), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("CL_DEVICE_MAX_MEM_ALLOC_SIZE"), std::string::npos) << e.what();
}

// COAMD_MAX_ALLOC_MB caps the largest allocation (a small device, simulated): a tensor over it is
// out of memory naming the tensor and the limit, and nothing is allocated.
TEST(Tensors, AllocationCapMakesALargerTensorOutOfMemory) {
  ScopedEnv env("COAMD_MAX_ALLOC_MB", "1");
  Context small;
  EXPECT_EQ(small.info().max_allocation, cl_ulong{1} << 20);
  EXPECT_NO_THROW(make_tensor(small, {(1 << 20) / 4}, "fits"));
  Error e = expect_error([&] { make_tensor(small, {(1 << 20) / 4 + 1}, "activations"); }, Status::out_of_memory);
  EXPECT_NE(std::string(e.what()).find("tensor 'activations' needs 1048580 bytes"), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("1048576 bytes (CL_DEVICE_MAX_MEM_ALLOC_SIZE"), std::string::npos) << e.what();
}

TEST(Tensors, MalformedAllocationCapIsAnError) {
  ScopedEnv env("COAMD_MAX_ALLOC_MB", "12x");
  Error e = expect_error([] { Context bad; }, Status::invalid_argument);
  EXPECT_NE(std::string(e.what()).find("COAMD_MAX_ALLOC_MB is '12x'"), std::string::npos) << e.what();
}

TEST(Arena, AlignsAndReportsExhaustion) {
  Arena arena(ctx(), 1000, "activations");
  Tensor a = arena.alloc({10}, "a");
  Tensor b = arena.alloc({3, 7}, "b");
  EXPECT_EQ(a.offset, 0u);
  EXPECT_EQ(b.offset % 64, 0u);
  EXPECT_GE(b.offset, 10u);
  Error e = expect_error([&] { arena.alloc({1000}, "c"); }, Status::out_of_memory);
  EXPECT_NE(std::string(e.what()).find("activations"), std::string::npos);
  arena.reset();
  EXPECT_EQ(arena.alloc({1000}, "c").offset, 0u);
}

TEST(ParamStore, FlatLayoutWithGradientsAtTheSameOffsets) {
  ParamStore store;
  store.add("w", {3, 5});
  store.add("b", {5});
  store.allocate(ctx());
  EXPECT_EQ(store.parameter_count(), 20);
  EXPECT_EQ(store.param("b").offset, store.grad("b").offset);
  EXPECT_EQ(store.param("b").offset % 16, 0u);
  EXPECT_GE(store.size(), 20u);
  auto grads = download(ctx(), store.flat_grads());
  for (float g : grads) EXPECT_EQ(g, 0.0f);
  expect_error([&] { store.param("missing"); }, Status::invalid_argument);
}

TEST(Profiling, RecordsOneTimingPerLaunch) {
  Context profiled(ContextOptions{"", true});
  Tensor x = make_tensor(profiled, {256}, "x");
  fill(profiled, x, 1.0f);
  profiled.launch("activation", "relu_forward", Range::linear(256), x, x, 256);
  profiled.launch("activation", "relu_forward", Range::linear(256), x, x, 256);
  auto timings = profiled.take_timings();
  ASSERT_EQ(timings.size(), 2u);
  EXPECT_EQ(timings[0].name, "activation.relu_forward");
  EXPECT_GE(timings[0].milliseconds, 0.0);
  EXPECT_EQ(profiled.launch_count(), 2u);
}

TEST(Tensors, StagedUploadsArriveInOrderAndCopyTheirData) {
  Context& c = ctx();
  Tensor t = make_tensor(c, {5}, "staged");
  Tensor sum = make_tensor(c, {5}, "sum");
  fill(c, sum, 0.0f);
  StagedUpload<float> staged;
  std::vector<float> data(5);
  float expected = 0.0f;
  for (int step = 1; step <= 5; ++step) {
    for (size_t i = 0; i < data.size(); ++i) data[i] = float(step * 10 + int(i));
    staged(c, t, data);
    data.assign(5, -1.0f);  // the upload owns a copy: changing the source must not matter
    ops::add_forward(c, sum, sum, t);
    expected += float(step * 10);
  }
  const std::vector<float> got = download(c, sum);
  for (size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], expected + 5.0f * float(i)) << i;
  EXPECT_EQ(download(c, t), (std::vector<float>{50, 51, 52, 53, 54}));
  std::vector<float> wrong(4);
  expect_error([&] { staged(c, t, wrong); }, Status::invalid_argument);
}

TEST(Startup, RecordsBuildsAndTheFirstLaunch) {
  Context fresh;
  EXPECT_EQ(fresh.startup().programs_built, 0);
  EXPECT_LT(fresh.startup().first_launch_seconds, 0.0);
  EXPECT_GE(fresh.startup().context_seconds, 0.0);
  Tensor x = make_tensor(fresh, {64}, "x");
  fresh.launch("activation", "relu_forward", Range::linear(64), x, x, 64);
  fresh.launch("activation", "relu_forward", Range::linear(64), x, x, 64);
  const StartupStats s = fresh.startup();
  EXPECT_EQ(s.programs_built, 1);  // the second launch reuses the program
  EXPECT_GT(s.build_seconds, 0.0);
  EXPECT_GE(s.first_launch_seconds, s.context_seconds + s.build_seconds);
}

}  // namespace
}  // namespace coamd::test
