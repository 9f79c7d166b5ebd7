#include "runtime/error.h"

namespace coamd {

const char* status_name(Status status) {
  switch (status) {
    case Status::ok: return "ok";
    case Status::invalid_argument: return "invalid argument";
    case Status::io_error: return "I/O error";
    case Status::format_error: return "format error";
    case Status::device_not_found: return "device not found";
    case Status::opencl_error: return "OpenCL error";
    case Status::build_error: return "kernel build error";
    case Status::out_of_memory: return "out of memory";
    case Status::numeric_error: return "numeric error";
    case Status::internal: return "internal error";
  }
  return "unknown status";
}

void fail(Status status, const std::string& message) { throw Error(status, message); }

const char* cl_error_name(cl_int code) {
  switch (code) {
#define COAMD_CL_ERROR(name) \
  case name: return #name;
    COAMD_CL_ERROR(CL_SUCCESS)
    COAMD_CL_ERROR(CL_DEVICE_NOT_FOUND)
    COAMD_CL_ERROR(CL_DEVICE_NOT_AVAILABLE)
    COAMD_CL_ERROR(CL_COMPILER_NOT_AVAILABLE)
    COAMD_CL_ERROR(CL_MEM_OBJECT_ALLOCATION_FAILURE)
    COAMD_CL_ERROR(CL_OUT_OF_RESOURCES)
    COAMD_CL_ERROR(CL_OUT_OF_HOST_MEMORY)
    COAMD_CL_ERROR(CL_PROFILING_INFO_NOT_AVAILABLE)
    COAMD_CL_ERROR(CL_MEM_COPY_OVERLAP)
    COAMD_CL_ERROR(CL_IMAGE_FORMAT_MISMATCH)
    COAMD_CL_ERROR(CL_IMAGE_FORMAT_NOT_SUPPORTED)
    COAMD_CL_ERROR(CL_BUILD_PROGRAM_FAILURE)
    COAMD_CL_ERROR(CL_MAP_FAILURE)
    COAMD_CL_ERROR(CL_MISALIGNED_SUB_BUFFER_OFFSET)
    COAMD_CL_ERROR(CL_EXEC_STATUS_ERROR_FOR_EVENTS_IN_WAIT_LIST)
    COAMD_CL_ERROR(CL_COMPILE_PROGRAM_FAILURE)
    COAMD_CL_ERROR(CL_LINKER_NOT_AVAILABLE)
    COAMD_CL_ERROR(CL_LINK_PROGRAM_FAILURE)
    COAMD_CL_ERROR(CL_DEVICE_PARTITION_FAILED)
    COAMD_CL_ERROR(CL_KERNEL_ARG_INFO_NOT_AVAILABLE)
    COAMD_CL_ERROR(CL_INVALID_VALUE)
    COAMD_CL_ERROR(CL_INVALID_DEVICE_TYPE)
    COAMD_CL_ERROR(CL_INVALID_PLATFORM)
    COAMD_CL_ERROR(CL_INVALID_DEVICE)
    COAMD_CL_ERROR(CL_INVALID_CONTEXT)
    COAMD_CL_ERROR(CL_INVALID_QUEUE_PROPERTIES)
    COAMD_CL_ERROR(CL_INVALID_COMMAND_QUEUE)
    COAMD_CL_ERROR(CL_INVALID_HOST_PTR)
    COAMD_CL_ERROR(CL_INVALID_MEM_OBJECT)
    COAMD_CL_ERROR(CL_INVALID_IMAGE_FORMAT_DESCRIPTOR)
    COAMD_CL_ERROR(CL_INVALID_IMAGE_SIZE)
    COAMD_CL_ERROR(CL_INVALID_SAMPLER)
    COAMD_CL_ERROR(CL_INVALID_BINARY)
    COAMD_CL_ERROR(CL_INVALID_BUILD_OPTIONS)
    COAMD_CL_ERROR(CL_INVALID_PROGRAM)
    COAMD_CL_ERROR(CL_INVALID_PROGRAM_EXECUTABLE)
    COAMD_CL_ERROR(CL_INVALID_KERNEL_NAME)
    COAMD_CL_ERROR(CL_INVALID_KERNEL_DEFINITION)
    COAMD_CL_ERROR(CL_INVALID_KERNEL)
    COAMD_CL_ERROR(CL_INVALID_ARG_INDEX)
    COAMD_CL_ERROR(CL_INVALID_ARG_VALUE)
    COAMD_CL_ERROR(CL_INVALID_ARG_SIZE)
    COAMD_CL_ERROR(CL_INVALID_KERNEL_ARGS)
    COAMD_CL_ERROR(CL_INVALID_WORK_DIMENSION)
    COAMD_CL_ERROR(CL_INVALID_WORK_GROUP_SIZE)
    COAMD_CL_ERROR(CL_INVALID_WORK_ITEM_SIZE)
    COAMD_CL_ERROR(CL_INVALID_GLOBAL_OFFSET)
    COAMD_CL_ERROR(CL_INVALID_EVENT_WAIT_LIST)
    COAMD_CL_ERROR(CL_INVALID_EVENT)
    COAMD_CL_ERROR(CL_INVALID_OPERATION)
    COAMD_CL_ERROR(CL_INVALID_GL_OBJECT)
    COAMD_CL_ERROR(CL_INVALID_BUFFER_SIZE)
    COAMD_CL_ERROR(CL_INVALID_MIP_LEVEL)
    COAMD_CL_ERROR(CL_INVALID_GLOBAL_WORK_SIZE)
    COAMD_CL_ERROR(CL_INVALID_PROPERTY)
    COAMD_CL_ERROR(CL_INVALID_IMAGE_DESCRIPTOR)
    COAMD_CL_ERROR(CL_INVALID_COMPILER_OPTIONS)
    COAMD_CL_ERROR(CL_INVALID_LINKER_OPTIONS)
    COAMD_CL_ERROR(CL_INVALID_DEVICE_PARTITION_COUNT)
    COAMD_CL_ERROR(CL_PLATFORM_NOT_FOUND_KHR)
#undef COAMD_CL_ERROR
    default: return "unknown OpenCL error";
  }
}

void check_cl(cl_int code, const char* call, const std::string& context) {
  if (code == CL_SUCCESS) return;
  std::string message = std::string(call) + " failed with " + cl_error_name(code) + " (" +
                        std::to_string(code) + ")";
  if (!context.empty()) message += ": " + context;
  const bool oom = code == CL_MEM_OBJECT_ALLOCATION_FAILURE || code == CL_OUT_OF_HOST_MEMORY ||
                   code == CL_OUT_OF_RESOURCES || code == CL_INVALID_BUFFER_SIZE;
  fail(oom ? Status::out_of_memory : Status::opencl_error, message);
}

}  // namespace coamd
