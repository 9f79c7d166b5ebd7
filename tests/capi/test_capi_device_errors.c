/* Device errors through the C API as a user meets them, on the tiny bundle (argv[1]): a device too
 * small for the request (COAMD_MAX_ALLOC_MB simulates one) is COAMD_OUT_OF_MEMORY naming the
 * tensor and the limit; a kernel that fails to build (a broken common.clh in COAMD_KERNEL_DIR,
 * which every program includes) is COAMD_BUILD_ERROR with the file and line, the OpenCL error and
 * the build log. Neither leaves a model or a motion behind, and a context made afterwards without
 * them generates. Leaks on these paths are the ASan stage's (scripts/sanitize.sh). */
#define _POSIX_C_SOURCE 200809L /* setenv, mkdir */
#include <stdlib.h>
#include <sys/stat.h>

#include "c_check.h"

#define REQUESTS 16

static const char* texts[REQUESTS];
static int frames[REQUESTS];
static coamd_motion* motions[REQUESTS];

/* Loads the bundle and generates REQUESTS motions of COAMD_MAX_FRAMES frames; returns the status
 * of the first call that fails (COAMD_OK when none does), and frees whatever was made. */
static coamd_status load_and_generate(const char* bundle) {
  coamd_context* ctx = NULL;
  coamd_model* model = NULL;
  coamd_generate_options o = coamd_generate_options_default();
  coamd_status s;
  int i;
  o.steps = 2;
  o.ode_steps = 2;
  s = coamd_context_init(NULL, &ctx);
  if (s == COAMD_OK) s = coamd_model_init(ctx, bundle, &model);
  if (s == COAMD_OK) {
    s = coamd_model_generate(model, texts, frames, REQUESTS, &o, motions);
    for (i = 0; s != COAMD_OK && i < REQUESTS; ++i) CHECK(motions[i] == NULL);
  } else {
    CHECK(model == NULL);
  }
  for (i = 0; i < REQUESTS; ++i) {
    coamd_motion_free(motions[i]);
    motions[i] = NULL;
  }
  coamd_model_free(model);
  coamd_context_free(ctx);
  return s;
}

int main(int argc, char** argv) {
  char kernel_dir[1024], header[1100];
  FILE* f;
  int i;
  coamd_status s;
  if (argc < 3) {
    fprintf(stderr, "usage: %s BUNDLE_DIR OUT_DIR\n", argv[0]);
    return 2;
  }
  for (i = 0; i < REQUESTS; ++i) {
    texts[i] = i % 2 ? "a person jumps up" : "a person walks forward";
    frames[i] = COAMD_MAX_FRAMES;
  }

  /* A device whose largest allocation is 1 MiB. */
  setenv("COAMD_MAX_ALLOC_MB", "1", 1);
  s = load_and_generate(argv[1]);
  printf("1 MiB device: %s: %s\n", coamd_status_name(s), coamd_last_error());
  CHECK(s == COAMD_OUT_OF_MEMORY);
  CHECK(strstr(coamd_last_error(), "tensor '") != NULL);
  CHECK(strstr(coamd_last_error(), "1048576 bytes (CL_DEVICE_MAX_MEM_ALLOC_SIZE") != NULL);
  unsetenv("COAMD_MAX_ALLOC_MB");

  /* A kernel header that does not compile. */
  mkdir(argv[2], 0755);
  snprintf(kernel_dir, sizeof kernel_dir, "%s/kernels", argv[2]);
  mkdir(kernel_dir, 0755);
  snprintf(header, sizeof header, "%s/common.clh", kernel_dir);
  f = fopen(header, "w");
  if (f == NULL) {
    fprintf(stderr, "cannot write %s\n", header);
    return 1;
  }
  fputs("#error a broken common header of test_capi_device_errors\n", f);
  fclose(f);
  setenv("COAMD_KERNEL_DIR", kernel_dir, 1);
  s = load_and_generate(argv[1]);
  printf("broken common.clh: %s: %.300s\n", coamd_status_name(s), coamd_last_error());
  CHECK(s == COAMD_BUILD_ERROR);
  CHECK(strstr(coamd_last_error(), "CL_BUILD_PROGRAM_FAILURE") != NULL);
  CHECK(strstr(coamd_last_error(), "Build log") != NULL);
  CHECK(strstr(coamd_last_error(), "common.clh:1:") != NULL);
  CHECK(strstr(coamd_last_error(), "a broken common header of test_capi_device_errors") != NULL);
  unsetenv("COAMD_KERNEL_DIR");

  /* Neither left state behind: the same requests on a fresh context succeed. */
  CHECK_OK(load_and_generate(argv[1]));
  return c_check_exit("test_capi_device_errors");
}
