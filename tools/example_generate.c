/* A C program on coamd's C API (include/coamd/coamd.h): generates a motion from a text, writes it
 * as .npy and GIF, and recognizes what it shows.
 *
 *   example_generate "a person walks forward" walk [BUNDLE_DIR]
 *
 * writes walk.npy and walk.gif; without BUNDLE_DIR it uses the default model built into coamd. */
#include <stdio.h>
#include <string.h>

#include "coamd/coamd.h"

static int failed(const char* what, coamd_status status) {
  fprintf(stderr, "example_generate: %s: %s: %s\n", what, coamd_status_name(status), coamd_last_error());
  return 1;
}

int main(int argc, char** argv) {
  coamd_context* ctx = NULL;
  coamd_model* model = NULL;
  coamd_motion* motion = NULL;
  coamd_generate_options options = coamd_generate_options_default();
  coamd_status s;
  const char* texts[1];
  int frames = 0, found = 0, i, indices[3], rc = 1;
  float scores[3];
  char path[4096], name[256];
  if (argc < 3 || argc > 4) {
    fprintf(stderr, "usage: example_generate TEXT OUT_PREFIX [BUNDLE_DIR]\n");
    return 2;
  }
  texts[0] = argv[1];
  options.seed = 1;
  if ((s = coamd_context_init(NULL, &ctx)) != COAMD_OK) return failed("context", s);
  if ((s = coamd_model_init(ctx, argc == 4 ? argv[3] : NULL, &model)) != COAMD_OK) {
    failed("model", s);
    goto done;
  }
  /* NULL lengths: the model's length predictor draws one. */
  if ((s = coamd_model_generate(model, texts, NULL, 1, &options, &motion)) != COAMD_OK) {
    failed("generate", s);
    goto done;
  }
  coamd_motion_frames(motion, &frames);
  snprintf(path, sizeof path, "%s.npy", argv[2]);
  if ((s = coamd_motion_write_npy(motion, path)) != COAMD_OK) {
    failed(path, s);
    goto done;
  }
  snprintf(path, sizeof path, "%s.gif", argv[2]);
  if ((s = coamd_motion_write_gif(motion, path, argv[1])) != COAMD_OK) {
    failed(path, s);
    goto done;
  }
  printf("%d frames (%.1f s) written to %s.npy and %s.gif\n", frames, frames / (double)COAMD_FPS, argv[2], argv[2]);
  /* Against the model's own classes (labels NULL). */
  if ((s = coamd_model_recognize(model, motion, NULL, 0, 3, indices, scores, &found)) != COAMD_OK) {
    failed("recognize", s);
    goto done;
  }
  for (i = 0; i < found; ++i) {
    coamd_model_class_name(model, indices[i], name, sizeof name, NULL);
    printf("  %.3f  %s\n", scores[i], name);
  }
  rc = 0;
done:
  coamd_motion_free(motion);
  coamd_model_free(model);
  coamd_context_free(ctx);
  return rc;
}
