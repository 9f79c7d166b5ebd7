/* coamd C API: the surface for other languages. Opaque handles with _init / _free pairs; every
 * function returns a coamd_status and never aborts. After a failure, coamd_last_error() returns
 * the message of the calling thread's last failed call (file, tensor, OpenCL call, build log). */
#ifndef COAMD_COAMD_H
#define COAMD_COAMD_H

#include <stddef.h>

/* Marks what the shared library exports; everything else in it is hidden. */
#if defined(__GNUC__)
#define COAMD_API __attribute__((visibility("default")))
#else
#define COAMD_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

typedef enum coamd_status {
  COAMD_OK = 0,
  COAMD_INVALID_ARGUMENT = 1,
  COAMD_IO_ERROR = 2,
  COAMD_FORMAT_ERROR = 3,
  COAMD_DEVICE_NOT_FOUND = 4,
  COAMD_OPENCL_ERROR = 5,
  COAMD_BUILD_ERROR = 6,
  COAMD_OUT_OF_MEMORY = 7,
  COAMD_NUMERIC_ERROR = 8,
  COAMD_INTERNAL_ERROR = 9
} coamd_status;

typedef struct coamd_context coamd_context;

/* A short name for a status, e.g. "device not found". */
COAMD_API const char* coamd_status_name(coamd_status status);

/* The message of the calling thread's last failed call; "" if none. Valid until the next call. */
COAMD_API const char* coamd_last_error(void);

/* The library version, "MAJOR.MINOR.PATCH". */
COAMD_API const char* coamd_version(void);

/* Number of OpenCL devices over all platforms. */
COAMD_API coamd_status coamd_device_count(int* count);

/* A description of device `index` (name, platform, type, memory...) copied into buf (NUL-terminated,
 * truncated to size). `needed`, if not NULL, receives the full length plus one. */
COAMD_API coamd_status coamd_device_describe(int index, char* buf, size_t size,
                                             size_t* needed);

/* Opens a context on a device: `device` is an index ("0"), a part of the device name, or NULL / ""
 * for the default (COAMD_DEVICE, else the first GPU, else the first device). */
COAMD_API coamd_status coamd_context_init(const char* device, coamd_context** out);
COAMD_API void coamd_context_free(coamd_context* ctx);

/* The name of the context's device, copied into buf as coamd_device_describe does. */
COAMD_API coamd_status coamd_context_device_name(const coamd_context* ctx, char* buf,
                                                 size_t size, size_t* needed);

/* Runs every op on the device against the CPU reference; *passed is 1 when all agree. */
COAMD_API coamd_status coamd_context_selftest(coamd_context* ctx, int* passed);

#ifdef __cplusplus
}
#endif

#endif /* COAMD_COAMD_H */
