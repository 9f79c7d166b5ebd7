/* The default model compiled into the library (the three files under model/): coamd_model_init with NULL
 * loads it, and it generates. Skipped (exit 77) in a build without it. */
#include "c_check.h"

int main(void) {
  coamd_context* ctx = NULL;
  coamd_model* model = NULL;
  coamd_motion* motion = NULL;
  const char* texts[] = {"a person walks forward"};
  const int frames[] = {40};
  coamd_generate_options o = coamd_generate_options_default();
  int has = 0, classes = 0, found = 0, indices[3];
  float scores[3];
  REQUIRE_OK(coamd_has_default_model(&has));
  if (!has) {
    printf("SKIP: this build has no default model (model/ lacks its safetensors files, or COAMD_EMBED_MODEL=OFF)\n");
    return 77;
  }
  REQUIRE_OK(coamd_context_init(NULL, &ctx));
  REQUIRE_OK(coamd_model_init(ctx, NULL, &model));
  CHECK_OK(coamd_model_class_count(model, &classes));
  CHECK(classes > 0);
  o.steps = 4;
  o.ode_steps = 4;
  REQUIRE_OK(coamd_model_generate(model, texts, frames, 1, &o, &motion));
  CHECK_OK(coamd_model_recognize(model, motion, NULL, 0, 3, indices, scores, &found));
  CHECK(found == (classes < 3 ? classes : 3));
  coamd_motion_free(motion);
  coamd_model_free(model);
  coamd_context_free(ctx);
  return c_check_exit("test_capi_default_model");
}
