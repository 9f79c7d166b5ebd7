// Runtime: device discovery and selection, program builds, tensors, arenas, the parameter store.
#include <cstdlib>

#include "op_test.h"
#include "ops/elementwise.h"
#include "runtime/context.h"
#include "runtime/kernel_sources.h"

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
  expect_error([&] { make_tensor(ctx(), {too_many}, "huge"); }, Status::out_of_memory);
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
