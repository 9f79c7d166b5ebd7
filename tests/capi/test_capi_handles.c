/* Handles used after their _free, freed twice, or never made (issue 15), on the tiny bundle
 * (argv[1]): each call is COAMD_INVALID_ARGUMENT saying the handle is not live, a second _free
 * is ignored, and freeing a context frees the models still on it. The library looks such handles
 * up by address without reading them, so the ASan stage (scripts/sanitize.sh) sees no use after
 * free either. */
#include "c_check.h"

/* Two frames of a still pose. */
static coamd_motion* stand_still(void) {
  float xyz[COAMD_JOINTS * 3 * 2] = {0};
  coamd_motion* motion = NULL;
  int i;
  for (i = 0; i < COAMD_JOINTS * 2; ++i) xyz[3 * i + 1] = 0.05f * (float)(i % COAMD_JOINTS); /* joints apart in y */
  if (coamd_motion_init(xyz, 2, COAMD_JOINTS, &motion) != COAMD_OK)
    fprintf(stderr, "coamd_motion_init: %s\n", coamd_last_error());
  return motion;
}

int main(int argc, char** argv) {
  coamd_context* ctx = NULL;
  coamd_model* model = NULL;
  coamd_motion* motion;
  int frames = 0, size = 0;
  char name[64];
  struct { double pretend; } not_a_handle;
  if (argc < 2) {
    fprintf(stderr, "usage: %s BUNDLE_DIR\n", argv[0]);
    return 2;
  }

  /* Motions. */
  motion = stand_still();
  CHECK(motion != NULL);
  CHECK_OK(coamd_motion_frames(motion, &frames));
  CHECK(frames == 2);
  coamd_motion_free(motion);
  CHECK_STATUS(coamd_motion_frames(motion, &frames), COAMD_INVALID_ARGUMENT, "motion is not a live handle");
  CHECK_STATUS(coamd_motion_write_npy(motion, "never-written.npy"), COAMD_INVALID_ARGUMENT, "not a live handle");
  coamd_motion_free(motion); /* twice: ignored */
  CHECK_STATUS(coamd_motion_frames((const coamd_motion*)&not_a_handle, &frames), COAMD_INVALID_ARGUMENT,
               "not a live handle");
  coamd_motion_free((coamd_motion*)&not_a_handle); /* ignored */

  /* Contexts and models. */
  REQUIRE_OK(coamd_context_init(NULL, &ctx));
  REQUIRE_OK(coamd_model_init(ctx, argv[1], &model));
  CHECK_OK(coamd_model_embedding_size(model, &size));
  motion = stand_still();
  coamd_model_free(model);
  CHECK_STATUS(coamd_model_embedding_size(model, &size), COAMD_INVALID_ARGUMENT, "model is not a live handle");
  CHECK_STATUS(coamd_model_embed_motions(model, (const coamd_motion* const*)&motion, 1, COAMD_EMBEDDING_MOTION,
                                         NULL, 0),
               COAMD_INVALID_ARGUMENT, "not a live handle");
  coamd_model_free(model); /* twice: ignored */

  /* A context freed before its model: the model goes with it. */
  REQUIRE_OK(coamd_model_init(ctx, argv[1], &model));
  coamd_context_free(ctx);
  CHECK_STATUS(coamd_context_device_name(ctx, name, sizeof name, NULL), COAMD_INVALID_ARGUMENT,
               "ctx is not a live handle");
  CHECK_STATUS(coamd_model_init(ctx, argv[1], &model), COAMD_INVALID_ARGUMENT, "ctx is not a live handle");
  CHECK(model == NULL);
  coamd_context_free(ctx); /* twice: ignored */
  coamd_motion_free(motion);
  return c_check_exit("test_capi_handles");
}
