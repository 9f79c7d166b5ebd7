#include "runtime/device.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <sstream>

#include "runtime/error.h"

namespace coamd {
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string trimmed(std::string s) {
  while (!s.empty() && (s.back() == '\0' || std::isspace(static_cast<unsigned char>(s.back()))))
    s.pop_back();
  return s;
}

template <cl_device_info Param>
auto device_query(const cl::Device& d) {
  cl_int err = CL_SUCCESS;
  auto value = d.getInfo<Param>(&err);
  check_cl(err, "clGetDeviceInfo");
  return value;
}

// COAMD_MAX_ALLOC_MB: a cap on the largest single device allocation, below the device's own
// (a device shared with other work; tests simulate a small device with it). 0 or unset: none.
cl_ulong allocation_cap() {
  const char* env = std::getenv("COAMD_MAX_ALLOC_MB");
  if (env == nullptr || *env == '\0') return 0;
  char* end = nullptr;
  const long long mib = std::strtoll(env, &end, 10);
  if (*end != '\0' || mib < 0)
    fail(Status::invalid_argument,
         "COAMD_MAX_ALLOC_MB is '" + std::string(env) + "'; give a whole number of MiB (0: no cap)");
  return static_cast<cl_ulong>(mib) << 20;
}

}  // namespace

bool DeviceInfo::is_pocl() const {
  return lower(platform).find("portable computing language") != std::string::npos ||
         lower(device_version).find("pocl") != std::string::npos;
}

std::string DeviceInfo::type_name() const {
  if (type & CL_DEVICE_TYPE_GPU) return "GPU";
  if (type & CL_DEVICE_TYPE_CPU) return "CPU";
  if (type & CL_DEVICE_TYPE_ACCELERATOR) return "accelerator";
  return "other";
}

std::vector<DeviceInfo> list_devices() {
  std::vector<cl::Platform> platforms;
  cl_int err = cl::Platform::get(&platforms);
  if (err == CL_PLATFORM_NOT_FOUND_KHR) return {};
  check_cl(err, "clGetPlatformIDs", "enumerating OpenCL platforms");
  std::vector<DeviceInfo> result;
  const cl_ulong cap = allocation_cap();
  for (const auto& platform : platforms) {
    std::vector<cl::Device> devices;
    if (platform.getDevices(CL_DEVICE_TYPE_ALL, &devices) != CL_SUCCESS) continue;
    const std::string platform_name = trimmed(platform.getInfo<CL_PLATFORM_NAME>());
    for (const auto& d : devices) {
      DeviceInfo info;
      info.index = static_cast<int>(result.size());
      info.platform = platform_name;
      info.name = trimmed(device_query<CL_DEVICE_NAME>(d));
      info.vendor = trimmed(device_query<CL_DEVICE_VENDOR>(d));
      info.driver_version = trimmed(device_query<CL_DRIVER_VERSION>(d));
      info.device_version = trimmed(device_query<CL_DEVICE_VERSION>(d));
      info.opencl_c_version = trimmed(device_query<CL_DEVICE_OPENCL_C_VERSION>(d));
      info.type = device_query<CL_DEVICE_TYPE>(d);
      info.compute_units = device_query<CL_DEVICE_MAX_COMPUTE_UNITS>(d);
      info.global_memory = device_query<CL_DEVICE_GLOBAL_MEM_SIZE>(d);
      info.local_memory = device_query<CL_DEVICE_LOCAL_MEM_SIZE>(d);
      info.max_allocation = device_query<CL_DEVICE_MAX_MEM_ALLOC_SIZE>(d);
      if (cap != 0) info.max_allocation = std::min(info.max_allocation, cap);
      info.max_work_group_size = device_query<CL_DEVICE_MAX_WORK_GROUP_SIZE>(d);
      info.mem_base_addr_align_bits = device_query<CL_DEVICE_MEM_BASE_ADDR_ALIGN>(d);
      const std::string extensions = device_query<CL_DEVICE_EXTENSIONS>(d);
      info.fp16 = extensions.find("cl_khr_fp16") != std::string::npos;
      info.fp64 = extensions.find("cl_khr_fp64") != std::string::npos;
      info.device = d;
      result.push_back(std::move(info));
    }
  }
  return result;
}

std::string describe_devices(const std::vector<DeviceInfo>& devices) {
  if (devices.empty())
    return "  (no OpenCL device found: install an OpenCL driver, e.g. Debian's pocl-opencl-icd)\n";
  std::ostringstream out;
  for (const auto& d : devices) {
    out << "  [" << d.index << "] " << d.name << " | platform: " << d.platform
        << " | vendor: " << d.vendor << " | " << d.type_name() << " | driver " << d.driver_version
        << " | " << d.opencl_c_version << " | " << d.compute_units << " CU | global "
        << (d.global_memory >> 20) << " MiB | local " << (d.local_memory >> 10) << " KiB | fp16 "
        << (d.fp16 ? "yes" : "no") << " | fp64 " << (d.fp64 ? "yes" : "no") << "\n";
  }
  return out.str();
}

DeviceInfo select_device(const std::string& spec_in) {
  std::string spec = spec_in;
  std::string source = "--device";
  if (spec.empty()) {
    if (const char* env = std::getenv("COAMD_DEVICE")) {
      spec = env;
      source = "COAMD_DEVICE";
    }
  }
  const auto devices = list_devices();
  if (devices.empty())
    fail(Status::device_not_found, "no OpenCL device found.\n" + describe_devices(devices));
  if (spec.empty()) {
    for (const auto& d : devices)
      if (d.type & CL_DEVICE_TYPE_GPU) return d;
    return devices.front();
  }
  const bool numeric = std::all_of(spec.begin(), spec.end(),
                                   [](unsigned char c) { return std::isdigit(c) != 0; });
  if (numeric) {
    const long index = std::strtol(spec.c_str(), nullptr, 10);
    if (index >= 0 && index < static_cast<long>(devices.size())) return devices[index];
  } else {
    const std::string needle = lower(spec);
    for (const auto& d : devices)
      if (lower(d.platform + " " + d.name + " " + d.vendor).find(needle) != std::string::npos)
        return d;
  }
  fail(Status::device_not_found, "no OpenCL device matches " + source + " '" + spec +
                                     "' (give an index or a part of the name). Devices:\n" +
                                     describe_devices(devices));
}

}  // namespace coamd
