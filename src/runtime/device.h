// Device discovery and selection across every OpenCL platform.
#pragma once

#include <string>
#include <vector>

#include "runtime/opencl.h"

namespace coamd {

struct DeviceInfo {
  int index = 0;  // position in list_devices(), across all platforms
  std::string platform;
  std::string name;
  std::string vendor;
  std::string driver_version;
  std::string device_version;  // e.g. "OpenCL 1.2 pocl ..."
  std::string opencl_c_version;
  cl_device_type type = 0;
  cl_uint compute_units = 0;
  cl_ulong global_memory = 0;
  cl_ulong local_memory = 0;
  cl_ulong max_allocation = 0;  // CL_DEVICE_MAX_MEM_ALLOC_SIZE, or COAMD_MAX_ALLOC_MB when lower
  size_t max_work_group_size = 0;
  cl_uint mem_base_addr_align_bits = 0;
  bool fp16 = false;
  bool fp64 = false;
  bool is_cpu() const { return (type & CL_DEVICE_TYPE_CPU) != 0; }
  bool is_pocl() const;
  std::string type_name() const;
  cl::Device device;
};

// Every device of every platform; a platform that fails to enumerate is skipped.
std::vector<DeviceInfo> list_devices();

// One line per device, for `coamd devices` and for error messages.
std::string describe_devices(const std::vector<DeviceInfo>& devices);

// Picks a device by spec: a decimal index into list_devices(), or a case-insensitive substring of
// "<platform> <name> <vendor>". An empty spec reads COAMD_DEVICE, and if that is unset picks the
// first GPU, else the first device. No match is Status::device_not_found listing what exists.
DeviceInfo select_device(const std::string& spec);

}  // namespace coamd
