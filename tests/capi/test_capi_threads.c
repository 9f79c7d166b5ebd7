/* The C API from several threads at once, on the tiny bundle (argv[1]): each thread its own context
 * and model generating with its own seed, which must give the motion one thread alone gives; two
 * threads sharing one model (the context's lock serialises them); and coamd_last_error kept per
 * thread while the others succeed and fail. */
#define _POSIX_C_SOURCE 200809L /* pthread barriers */
#include <pthread.h>
#include <stdlib.h>

#include "c_check.h"

#define THREADS 3
#define FRAMES 20

static const char* bundle;
static pthread_barrier_t barrier;
static float reference[THREADS][FRAMES * COAMD_JOINTS * 3];

typedef struct job {
  int index;
  coamd_model* shared; /* NULL: make an own context and model */
  int failures;
  char error[256];
} job;

static coamd_generate_options options_for(int index) {
  coamd_generate_options o = coamd_generate_options_default();
  o.seed = 100u + (unsigned)index;
  o.steps = 2;
  o.ode_steps = 2;
  return o;
}

/* One motion of FRAMES frames for thread `index`'s seed into out. */
static coamd_status generate_into(coamd_model* model, int index, float* out) {
  const char* texts[] = {index % 2 ? "a person jumps up" : "a person walks forward"};
  const int frames[] = {FRAMES};
  coamd_generate_options o = options_for(index);
  coamd_motion* motion = NULL;
  coamd_status s = coamd_model_generate(model, texts, frames, 1, &o, &motion);
  if (s == COAMD_OK) s = coamd_motion_copy(motion, out, FRAMES * COAMD_JOINTS * 3, NULL);
  coamd_motion_free(motion);
  return s;
}

static void* run(void* arg) {
  job* j = (job*)arg;
  coamd_context* ctx = NULL;
  coamd_model* model = j->shared;
  float got[FRAMES * COAMD_JOINTS * 3];
  char missing[64];
  snprintf(missing, sizeof missing, "/nonexistent/thread-%d.npy", j->index);
  if (!model && (coamd_context_init(NULL, &ctx) != COAMD_OK || coamd_model_init(ctx, bundle, &model) != COAMD_OK)) {
    snprintf(j->error, sizeof j->error, "thread %d: set-up: %s", j->index, coamd_last_error());
    ++j->failures;
    pthread_barrier_wait(&barrier);
    pthread_barrier_wait(&barrier);
    coamd_context_free(ctx);
    return NULL;
  }
  /* Every thread fails with its own path at once; each then reads its own message. */
  {
    coamd_motion* none = NULL;
    if (coamd_motion_read(missing, NULL, &none) != COAMD_IO_ERROR) ++j->failures;
  }
  pthread_barrier_wait(&barrier);
  if (strstr(coamd_last_error(), missing) == NULL) {
    snprintf(j->error, sizeof j->error, "thread %d: its error reads '%s'", j->index, coamd_last_error());
    ++j->failures;
  }
  if (generate_into(model, j->index, got) != COAMD_OK) {
    snprintf(j->error, sizeof j->error, "thread %d: generate: %s", j->index, coamd_last_error());
    ++j->failures;
  } else if (memcmp(got, reference[j->index], sizeof got) != 0) {
    snprintf(j->error, sizeof j->error, "thread %d: another motion than one thread alone makes", j->index);
    ++j->failures;
  }
  /* Again while the others may still generate. */
  {
    coamd_motion* none = NULL;
    if (coamd_motion_read(missing, NULL, &none) != COAMD_IO_ERROR || strstr(coamd_last_error(), missing) == NULL) {
      snprintf(j->error, sizeof j->error, "thread %d: its error reads '%s'", j->index, coamd_last_error());
      ++j->failures;
    }
  }
  pthread_barrier_wait(&barrier);
  if (strstr(coamd_last_error(), missing) == NULL) {
    snprintf(j->error, sizeof j->error, "thread %d: after the others, its error reads '%s'", j->index,
             coamd_last_error());
    ++j->failures;
  }
  if (!j->shared) {
    coamd_model_free(model);
    coamd_context_free(ctx);
  }
  return NULL;
}

static void run_threads(int count, coamd_model* shared) {
  pthread_t threads[THREADS];
  job jobs[THREADS];
  int i;
  pthread_barrier_init(&barrier, NULL, (unsigned)count);
  for (i = 0; i < count; ++i) {
    jobs[i].index = i;
    jobs[i].shared = shared;
    jobs[i].failures = 0;
    jobs[i].error[0] = '\0';
    CHECK(pthread_create(&threads[i], NULL, run, &jobs[i]) == 0);
  }
  for (i = 0; i < count; ++i) {
    pthread_join(threads[i], NULL);
    if (jobs[i].failures) fprintf(stderr, "%s\n", jobs[i].error[0] ? jobs[i].error : "a check failed");
    CHECK(jobs[i].failures == 0);
  }
  pthread_barrier_destroy(&barrier);
}

int main(int argc, char** argv) {
  coamd_context* ctx = NULL;
  coamd_model* model = NULL;
  int i;
  if (argc < 2) {
    fprintf(stderr, "usage: %s BUNDLE_DIR\n", argv[0]);
    return 2;
  }
  bundle = argv[1];
  REQUIRE_OK(coamd_context_init(NULL, &ctx));
  REQUIRE_OK(coamd_model_init(ctx, bundle, &model));
  for (i = 0; i < THREADS; ++i) REQUIRE_OK(generate_into(model, i, reference[i]));
  CHECK(memcmp(reference[0], reference[1], sizeof reference[0]) != 0);
  /* Each thread its own context and model. */
  run_threads(THREADS, NULL);
  /* Two threads on one model: serialised by its context's lock, the same motions. */
  run_threads(2, model);
  coamd_model_free(model);
  coamd_context_free(ctx);
  return c_check_exit("test_capi_threads");
}
