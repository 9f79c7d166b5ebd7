/* Soak: generation requests in a loop on one context and model (the tiny bundle, argv[1]), as a
 * server would run them: prompts, lengths and seeds vary, every tenth request is a bad one (its
 * error path), and resident memory (/proc/self/statm) is sampled every tenth of the run. Once warm
 * (the first fifth: kernels built, arenas grown), memory must stop growing: no later sample exceeds
 * the first fifth's highest by more than a bound. On PoCL the device's buffers are host
 * memory, so the samples count them too. Requests: argv[3] (default 100; scripts/soak.sh runs
 * 1000). Under ASan the bound is not checked (its quarantine holds freed memory back on purpose);
 * its leak check at exit is the stronger test there. */
#define _POSIX_C_SOURCE 200809L
#include <stdlib.h>
#include <unistd.h>

#include "c_check.h"

#if defined(__SANITIZE_ADDRESS__)
#define UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define UNDER_ASAN 1
#endif
#endif

/* Growth allowed after warm-up: generous against allocator noise (samples of one run moved by up
 * to 17 MiB without a trend: freed arenas of other lengths go back to the system or not). A leak
 * of a request's device buffers passes it within 100 requests; one of its motion alone (52 KB at
 * 196 frames) only within the 1000 of scripts/soak.sh. */
#define GROWTH_LIMIT_MIB 32.0

static double resident_mib(void) {
  long pages_total = 0, pages_resident = 0;
  FILE* f = fopen("/proc/self/statm", "r");
  if (f == NULL) return -1;
  if (fscanf(f, "%ld %ld", &pages_total, &pages_resident) != 2) pages_resident = -1;
  fclose(f);
  return (double)pages_resident * (double)sysconf(_SC_PAGESIZE) / (1024.0 * 1024.0);
}

int main(int argc, char** argv) {
  static const char* prompts[] = {"a person walks forward", "a person jumps up", "someone waves a hand",
                                  "a person walks forward then jumps up"};
  static float buf[COAMD_MAX_FRAMES * COAMD_JOINTS * 3];
  coamd_context* ctx = NULL;
  coamd_model* model = NULL;
  int requests = 100, every, i, samples = 0;
  double warm = -1, highest = 0;
  if (argc < 2) {
    fprintf(stderr, "usage: %s BUNDLE_DIR [OUT_DIR] [REQUESTS]\n", argv[0]);
    return 2;
  }
  if (argc > 3) requests = atoi(argv[3]);
  if (requests < 10) requests = 10;
  every = requests / 10;
  REQUIRE_OK(coamd_context_init(NULL, &ctx));
  REQUIRE_OK(coamd_model_init(ctx, argv[1], &model));
  printf("request 0: rss %.1f MiB\n", resident_mib());
  fflush(stdout);
  for (i = 1; i <= requests; ++i) {
    coamd_generate_options o = coamd_generate_options_default();
    const char* text = prompts[i % 4];
    int frames = 4 + (i * 37) % (COAMD_MAX_FRAMES - 3);
    coamd_motion* motion = NULL;
    o.seed = (unsigned)i;
    o.steps = 2;
    o.ode_steps = 2;
    o.guidance = i % 3 != 0;
    if (i % 10 == 0) {
      int bad_frames = COAMD_MAX_FRAMES + 1;
      CHECK_STATUS(coamd_model_generate(model, &text, &bad_frames, 1, &o, &motion), COAMD_INVALID_ARGUMENT, "frames");
      CHECK(motion == NULL);
    }
    if (coamd_model_generate(model, &text, &frames, 1, &o, &motion) != COAMD_OK) {
      fprintf(stderr, "request %d failed: %s\n", i, coamd_last_error());
      ++c_check_failures;
      break;
    }
    CHECK_OK(coamd_motion_copy(motion, buf, sizeof buf / sizeof buf[0], NULL));
    coamd_motion_free(motion);
    if (i % every == 0) {
      const double rss = resident_mib();
      printf("request %d: rss %.1f MiB\n", i, rss);
      fflush(stdout);
      ++samples;
      if (samples <= 2 && rss > warm) warm = rss; /* the first fifth */
      if (samples > 2 && rss > highest) highest = rss;
    }
  }
  if (warm > 0 && highest > 0) {
    printf("growth after warm-up: %.1f MiB (limit %.0f MiB)\n", highest - warm, GROWTH_LIMIT_MIB);
#ifndef UNDER_ASAN
    CHECK(highest - warm <= GROWTH_LIMIT_MIB);
#endif
  }
  coamd_model_free(model);
  coamd_context_free(ctx);
  return c_check_exit("test_capi_soak");
}
