/* The C API on a tiny random model bundle (argv[1], written by make_tiny_bundle): every argument's
 * status and message, generation (lengths given and predicted, determinism by seed, options
 * changing the result), editing (kept frames bit-identical), recognition against the cosines of
 * the embeddings, embeddings of unit length, and writing / reading .npy, BVH and GIF. */
#define _POSIX_C_SOURCE 200809L /* mkdir, stat */
#include <math.h>
#include <stdlib.h>
#include <sys/stat.h>

#include "c_check.h"

static coamd_generate_options fast_options(unsigned int seed) {
  coamd_generate_options o = coamd_generate_options_default();
  o.seed = seed;
  o.steps = 3;
  o.ode_steps = 2;
  return o;
}

static const float* values(const coamd_motion* m) {
  const float* xyz = NULL;
  return coamd_motion_data(m, &xyz) == COAMD_OK ? xyz : NULL;
}

static int frames_of(const coamd_motion* m) {
  int frames = -1;
  coamd_motion_frames(m, &frames);
  return frames;
}

static int same_motion(const coamd_motion* a, const coamd_motion* b) {
  const int frames = frames_of(a);
  return frames == frames_of(b) && memcmp(values(a), values(b), sizeof(float) * frames * COAMD_JOINTS * 3) == 0;
}

/* The largest max - min of a bone's length over the frames (SMPL-22 parents). */
static double bone_variation(const coamd_motion* m) {
  static const int parents[COAMD_JOINTS] = {-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19};
  const float* v = values(m);
  double worst = 0;
  int j, t, c;
  for (j = 1; v && j < COAMD_JOINTS; ++j) {
    double lo = 1e30, hi = -1e30;
    for (t = 0; t < frames_of(m); ++t) {
      double d2 = 0;
      for (c = 0; c < 3; ++c) {
        const double d = v[(t * COAMD_JOINTS + j) * 3 + c] - v[(t * COAMD_JOINTS + parents[j]) * 3 + c];
        d2 += d * d;
      }
      lo = sqrt(d2) < lo ? sqrt(d2) : lo;
      hi = sqrt(d2) > hi ? sqrt(d2) : hi;
    }
    worst = hi - lo > worst ? hi - lo : worst;
  }
  return worst;
}

static long file_size(const char* path) {
  struct stat st;
  return stat(path, &st) == 0 ? (long)st.st_size : -1;
}

static int starts_with(const char* path, const char* magic) {
  char head[16] = {0};
  FILE* f = fopen(path, "rb");
  size_t n = 0;
  if (!f) return 0;
  n = fread(head, 1, strlen(magic), f);
  fclose(f);
  return n == strlen(magic) && memcmp(head, magic, n) == 0;
}

static void check_options(coamd_model* model) {
  const char* texts[] = {"a person walks forward"};
  coamd_motion* out[1] = {(coamd_motion*)0x1};
  CHECK(isnan(coamd_generate_options_default().cfg_scale)); /* the model's own scale */
  coamd_generate_options o = fast_options(1);
  o.steps = 0;
  CHECK_STATUS(coamd_model_generate(model, texts, NULL, 1, &o, out), COAMD_INVALID_ARGUMENT, "options.steps");
  CHECK(out[0] == NULL);
  o = fast_options(1);
  o.ode_steps = -1;
  CHECK_STATUS(coamd_model_generate(model, texts, NULL, 1, &o, out), COAMD_INVALID_ARGUMENT, "options.ode_steps");
  o = fast_options(1);
  o.ode = (coamd_ode_solver)7;
  CHECK_STATUS(coamd_model_generate(model, texts, NULL, 1, &o, out), COAMD_INVALID_ARGUMENT, "options.ode");
  o = fast_options(1);
  o.cfg_scale = INFINITY; /* NaN is the model's own scale; an infinite one is refused */
  CHECK_STATUS(coamd_model_generate(model, texts, NULL, 1, &o, out), COAMD_INVALID_ARGUMENT, "cfg_scale");
  o = fast_options(1);
  o.gamma = INFINITY;
  CHECK_STATUS(coamd_model_generate(model, texts, NULL, 1, &o, out), COAMD_INVALID_ARGUMENT, "gamma");
  o = fast_options(1);
  o.guidance = 2;
  CHECK_STATUS(coamd_model_generate(model, texts, NULL, 1, &o, out), COAMD_INVALID_ARGUMENT, "options.guidance");
  o = fast_options(1);
  o.cleanup = 2;
  CHECK_STATUS(coamd_model_generate(model, texts, NULL, 1, &o, out), COAMD_INVALID_ARGUMENT, "options.cleanup");
  o = fast_options(1);
  o.weights = (coamd_guidance_weights)5;
  CHECK_STATUS(coamd_model_generate(model, texts, NULL, 1, &o, out), COAMD_INVALID_ARGUMENT, "options.weights");
}

static void check_generate_arguments(coamd_model* model) {
  const char* texts[] = {"a person walks forward", "a person jumps up"};
  const char* with_null[] = {"a person walks forward", NULL};
  const char* with_blank[] = {"a person walks forward", "  "};
  const char* not_utf8[] = {"a person walks forward", "a person \xff walks"};
  coamd_motion* out[2] = {(coamd_motion*)0x1, (coamd_motion*)0x1};
  const int too_short[] = {40, 3}, too_long[] = {COAMD_MAX_FRAMES + 1, 40}, negative[] = {-4, 40};
  coamd_generate_options o = fast_options(1);
  CHECK_STATUS(coamd_model_generate(NULL, texts, NULL, 2, &o, out), COAMD_INVALID_ARGUMENT, "model");
  CHECK(out[0] == NULL && out[1] == NULL);
  CHECK_STATUS(coamd_model_generate(model, NULL, NULL, 2, &o, out), COAMD_INVALID_ARGUMENT, "texts");
  CHECK_STATUS(coamd_model_generate(model, texts, NULL, 0, &o, out), COAMD_INVALID_ARGUMENT, "count");
  CHECK_STATUS(coamd_model_generate(model, texts, NULL, 2, &o, NULL), COAMD_INVALID_ARGUMENT, "motions");
  CHECK_STATUS(coamd_model_generate(model, with_null, NULL, 2, &o, out), COAMD_INVALID_ARGUMENT, "texts[1]");
  CHECK_STATUS(coamd_model_generate(model, with_blank, NULL, 2, &o, out), COAMD_INVALID_ARGUMENT, "texts[1] is empty");
  CHECK_STATUS(coamd_model_generate(model, not_utf8, NULL, 2, &o, out), COAMD_INVALID_ARGUMENT,
               "prompt 2 is not UTF-8 (byte 9)");
  CHECK_STATUS(coamd_model_generate(model, texts, too_short, 2, &o, out), COAMD_INVALID_ARGUMENT, "frames[1] is 3");
  CHECK_STATUS(coamd_model_generate(model, texts, too_long, 2, &o, out), COAMD_INVALID_ARGUMENT, "frames[0] is 197");
  CHECK_STATUS(coamd_model_generate(model, texts, negative, 2, &o, out), COAMD_INVALID_ARGUMENT, "frames[0]");
  CHECK(out[0] == NULL && out[1] == NULL);
  check_options(model);
}

static void check_motion_arguments(void) {
  float xyz[4 * COAMD_JOINTS * 3];
  coamd_motion* m = (coamd_motion*)0x1;
  size_t needed = 0;
  int i;
  for (i = 0; i < 4 * COAMD_JOINTS * 3; ++i) xyz[i] = 0.01f * (float)(i % 17);
  CHECK_STATUS(coamd_motion_init(NULL, 4, COAMD_JOINTS, &m), COAMD_INVALID_ARGUMENT, "xyz");
  CHECK(m == NULL);
  CHECK_STATUS(coamd_motion_init(xyz, 4, 21, &m), COAMD_INVALID_ARGUMENT, "joints is 21");
  CHECK_STATUS(coamd_motion_init(xyz, 0, COAMD_JOINTS, &m), COAMD_INVALID_ARGUMENT, "frames is 0");
  CHECK_STATUS(coamd_motion_init(xyz, 4, COAMD_JOINTS, NULL), COAMD_INVALID_ARGUMENT, "out");
  xyz[(3 * COAMD_JOINTS + 5) * 3 + 1] = NAN;
  CHECK_STATUS(coamd_motion_init(xyz, 4, COAMD_JOINTS, &m), COAMD_NUMERIC_ERROR, "frame 3, joint 5");
  CHECK(m == NULL);
  xyz[(3 * COAMD_JOINTS + 5) * 3 + 1] = 0;
  if (coamd_motion_init(xyz, 4, COAMD_JOINTS, &m) != COAMD_OK) {
    CHECK(!"a valid motion is refused");
    return;
  }
  CHECK_OK(coamd_motion_copy(m, NULL, 0, &needed));
  CHECK(needed == 4 * COAMD_JOINTS * 3);
  CHECK_STATUS(coamd_motion_copy(m, xyz, needed - 1, NULL), COAMD_INVALID_ARGUMENT, "buf holds");
  CHECK_STATUS(coamd_motion_copy(m, NULL, 5, NULL), COAMD_INVALID_ARGUMENT, "buf");
  CHECK_STATUS(coamd_motion_frames(NULL, &i), COAMD_INVALID_ARGUMENT, "motion");
  CHECK_STATUS(coamd_motion_write_npy(m, NULL), COAMD_INVALID_ARGUMENT, "path");
  CHECK_STATUS(coamd_motion_write_gif(m, "", NULL), COAMD_INVALID_ARGUMENT, "path");
  CHECK_STATUS(coamd_motion_write_bvh(NULL, "x.bvh"), COAMD_INVALID_ARGUMENT, "motion");
  coamd_motion_free(m);
  CHECK_STATUS(coamd_motion_read("/nonexistent/motion.npy", NULL, &m), COAMD_IO_ERROR, "/nonexistent/motion.npy");
  CHECK(m == NULL);
  coamd_motion_free(NULL);
}

static void check_model_loading(coamd_context* ctx, const char* bundle) {
  coamd_model* model = (coamd_model*)0x1;
  char ae[1024], recognizer[1024];
  CHECK_STATUS(coamd_model_init(NULL, bundle, &model), COAMD_INVALID_ARGUMENT, "ctx");
  CHECK(model == NULL);
  CHECK_STATUS(coamd_model_init(ctx, bundle, NULL), COAMD_INVALID_ARGUMENT, "out");
  CHECK_STATUS(coamd_model_init(ctx, "/nonexistent/bundle", &model), COAMD_IO_ERROR, "/nonexistent/bundle");
  CHECK(model == NULL);
  /* The autoencoder given where the generator goes: a format error naming the file. */
  snprintf(ae, sizeof ae, "%s/ae.safetensors", bundle);
  snprintf(recognizer, sizeof recognizer, "%s/recognizer.safetensors", bundle);
  CHECK_STATUS(coamd_model_init_files(ctx, ae, recognizer, ae, &model), COAMD_FORMAT_ERROR, "ae.safetensors");
  CHECK(model == NULL);
  coamd_model_free(NULL);
}

int main(int argc, char** argv) {
  coamd_context* ctx = NULL;
  coamd_model* model = NULL;
  const char* texts[] = {"a person walks forward", "someone waves a hand"};
  const int frames[] = {40, 0};
  coamd_motion *first[2] = {NULL, NULL}, *again[2] = {NULL, NULL}, *other[2] = {NULL, NULL};
  coamd_motion *unguided = NULL, *raw = NULL, *edited = NULL, *short_motion = NULL, *read_back = NULL;
  coamd_generate_options o = fast_options(3);
  int has = 0, embed = 0, classes = 0, found = 0, indices[3], i, f, d;
  float scores[3];
  float* embeddings;
  char path[1024], name[64];
  const char* out_dir;
  if (argc != 3) {
    fprintf(stderr, "usage: %s BUNDLE_DIR OUT_DIR\n", argv[0]);
    return 2;
  }
  out_dir = argv[2];
  mkdir(out_dir, 0755);
  REQUIRE_OK(coamd_context_init(NULL, &ctx));
  check_motion_arguments();
  check_model_loading(ctx, argv[1]);
  REQUIRE_OK(coamd_model_init(ctx, argv[1], &model));
  CHECK_OK(coamd_model_has_length_predictor(model, &has));
  CHECK(has == 1);
  CHECK_OK(coamd_model_embedding_size(model, &embed));
  CHECK(embed > 0);
  CHECK_OK(coamd_model_class_count(model, &classes));
  CHECK(classes == 3);
  CHECK_OK(coamd_model_class_name(model, 1, name, sizeof name, NULL));
  CHECK(strcmp(name, "jump up") == 0);
  CHECK_STATUS(coamd_model_class_name(model, 3, name, sizeof name, NULL), COAMD_INVALID_ARGUMENT, "class index 3");
  check_generate_arguments(model);

  /* Generation: the given length, a predicted one, the same motions for the same seed. */
  REQUIRE_OK(coamd_model_generate(model, texts, frames, 2, &o, first));
  CHECK(frames_of(first[0]) == 40);
  f = frames_of(first[1]);
  CHECK(f >= 4 && f <= COAMD_MAX_FRAMES && f % 4 == 0);
  for (i = 0; i < 2; ++i) {
    const float* v = values(first[i]);
    for (d = 0; v && d < frames_of(first[i]) * COAMD_JOINTS * 3; ++d) CHECK(isfinite(v[d]));
  }
  REQUIRE_OK(coamd_model_generate(model, texts, frames, 2, &o, again));
  CHECK(same_motion(first[0], again[0]) && same_motion(first[1], again[1]));
  o.seed = 4;
  REQUIRE_OK(coamd_model_generate(model, texts, frames, 2, &o, other));
  CHECK(!same_motion(first[0], other[0]));
  o.seed = 3;
  o.guidance = 0;
  REQUIRE_OK(coamd_model_generate(model, texts, frames, 1, &o, &unguided));
  CHECK(frames_of(unguided) == 40 && !same_motion(first[0], unguided));
  o.guidance = 1;
  /* The clean-up (on by default) fixes the bone lengths; cleanup 0 gives the network's own joints. */
  CHECK(coamd_generate_options_default().cleanup == 1);
  o.cleanup = 0;
  REQUIRE_OK(coamd_model_generate(model, texts, frames, 1, &o, &raw));
  CHECK(bone_variation(first[0]) < 1e-4 && bone_variation(raw) > 1e-3);
  o.cleanup = 1;

  /* Editing: inpaint regenerates tokens [2, 8) of 10, so frames 0-7 and 32-39 stay as given. */
  CHECK_STATUS(coamd_model_edit(model, first[0], "a person jumps up", (coamd_edit_mode)9, NULL, &o, &edited),
               COAMD_INVALID_ARGUMENT, "mode is 9");
  CHECK_STATUS(coamd_model_edit(model, first[0], "a person jumps up", COAMD_EDIT_INPAINT, "0s-1s", &o, &edited),
               COAMD_INVALID_ARGUMENT, "ranges must be NULL");
  CHECK_STATUS(coamd_model_edit(model, first[0], "a person jumps up", COAMD_EDIT_RANGES, NULL, &o, &edited),
               COAMD_INVALID_ARGUMENT, "ranges");
  CHECK_STATUS(coamd_model_edit(model, first[0], "a person jumps up", COAMD_EDIT_RANGES, "soon", &o, &edited),
               COAMD_INVALID_ARGUMENT, "soon");
  CHECK_STATUS(coamd_model_edit(model, first[0], "", COAMD_EDIT_INPAINT, NULL, &o, &edited), COAMD_INVALID_ARGUMENT,
               "text is empty");
  REQUIRE_OK(coamd_motion_init(values(first[0]), 3, COAMD_JOINTS, &short_motion));
  CHECK_STATUS(coamd_model_edit(model, short_motion, "a person jumps up", COAMD_EDIT_INPAINT, NULL, &o, &edited),
               COAMD_INVALID_ARGUMENT, "3 frames");
  CHECK(edited == NULL);
  REQUIRE_OK(coamd_model_edit(model, first[0], "a person jumps up", COAMD_EDIT_INPAINT, NULL, &o, &edited));
  CHECK(frames_of(edited) == 40);
  {
    const size_t frame = COAMD_JOINTS * 3;
    const float *a = values(first[0]), *b = values(edited);
    CHECK(memcmp(a, b, sizeof(float) * 8 * frame) == 0);
    CHECK(memcmp(a + 32 * frame, b + 32 * frame, sizeof(float) * 8 * frame) == 0);
    CHECK(memcmp(a + 8 * frame, b + 8 * frame, sizeof(float) * 24 * frame) != 0);
  }
  coamd_motion_free(edited);
  edited = NULL;
  REQUIRE_OK(coamd_model_edit(model, first[0], "a person jumps up", COAMD_EDIT_RANGES, "0.5s-1.0s", &o, &edited));
  CHECK(memcmp(values(first[0]), values(edited), sizeof(float) * 8 * COAMD_JOINTS * 3) == 0);

  /* Recognition: the best of the model's classes, whose scores are the embeddings' cosines. */
  CHECK_STATUS(coamd_model_recognize(model, first[0], NULL, 0, 0, indices, scores, &found), COAMD_INVALID_ARGUMENT,
               "top is 0");
  CHECK_STATUS(coamd_model_recognize(model, first[0], NULL, 2, 2, indices, scores, &found), COAMD_INVALID_ARGUMENT,
               "labels");
  CHECK_STATUS(coamd_model_recognize(model, first[0], texts, 0, 2, indices, scores, &found), COAMD_INVALID_ARGUMENT,
               "labels");
  CHECK_STATUS(coamd_model_recognize(model, first[0], NULL, 0, 2, NULL, scores, &found), COAMD_INVALID_ARGUMENT,
               "indices");
  coamd_motion_free(short_motion);
  REQUIRE_OK(coamd_motion_init(values(first[0]), 1, COAMD_JOINTS, &short_motion));
  CHECK_STATUS(coamd_model_recognize(model, short_motion, NULL, 0, 2, indices, scores, &found),
               COAMD_INVALID_ARGUMENT, "1 frames");
  CHECK(found == 0);
  REQUIRE_OK(coamd_model_recognize(model, first[0], NULL, 0, 5, indices, scores, &found));
  CHECK(found == 3);
  CHECK(indices[0] != indices[1] && indices[1] != indices[2] && indices[0] != indices[2]);
  CHECK(scores[0] >= scores[1] && scores[1] >= scores[2]);
  embeddings = malloc(sizeof(float) * 4 * embed);
  {
    const char* class_texts[3] = {"walk forward", "jump up", "wave a hand"};
    const coamd_motion* clips[] = {first[0]};
    CHECK_STATUS(coamd_model_embed_texts(model, class_texts, 3, embeddings, 3 * embed - 1), COAMD_INVALID_ARGUMENT,
                 "out holds");
    CHECK_STATUS(coamd_model_embed_motions(model, clips, 1, (coamd_embedding)4, embeddings, embed),
                 COAMD_INVALID_ARGUMENT, "which is 4");
    CHECK_STATUS(coamd_model_embed_motions(model, NULL, 1, COAMD_EMBEDDING_FUSED, embeddings, embed),
                 COAMD_INVALID_ARGUMENT, "motions");
    REQUIRE_OK(coamd_model_embed_texts(model, class_texts, 3, embeddings + embed, 3 * embed));
    REQUIRE_OK(coamd_model_embed_motions(model, clips, 1, COAMD_EMBEDDING_FUSED, embeddings, embed));
    for (i = 0; i < 4; ++i) {
      double norm = 0;
      for (d = 0; d < embed; ++d) norm += (double)embeddings[i * embed + d] * embeddings[i * embed + d];
      CHECK(fabs(norm - 1) < 1e-4);
    }
    for (i = 0; i < found; ++i) {
      double cosine = 0;
      for (d = 0; d < embed; ++d) cosine += (double)embeddings[d] * embeddings[(1 + indices[i]) * embed + d];
      CHECK(fabs(cosine - scores[i]) < 1e-4);
    }
    /* Custom labels: indices into them. */
    REQUIRE_OK(coamd_model_recognize(model, first[0], class_texts + 1, 2, 1, indices, scores, &found));
    CHECK(found == 1 && indices[0] >= 0 && indices[0] < 2);
  }
  /* Retrieval: the motions ranked by their cosine to the text's embedding. */
  {
    const coamd_motion* clips[3];
    const char* query = "walk forward";
    clips[0] = first[0];
    clips[1] = first[1];
    clips[2] = short_motion;
    CHECK_STATUS(coamd_model_retrieve(model, NULL, clips, 2, 2, indices, scores, &found), COAMD_INVALID_ARGUMENT,
                 "text");
    CHECK_STATUS(coamd_model_retrieve(model, query, clips, 0, 2, indices, scores, &found), COAMD_INVALID_ARGUMENT,
                 "count is 0");
    CHECK_STATUS(coamd_model_retrieve(model, query, clips, 2, 0, indices, scores, &found), COAMD_INVALID_ARGUMENT,
                 "top is 0");
    CHECK_STATUS(coamd_model_retrieve(model, query, clips, 3, 2, indices, scores, &found), COAMD_INVALID_ARGUMENT,
                 "motions[2]");
    CHECK(found == 0);
    REQUIRE_OK(coamd_model_retrieve(model, query, clips, 2, 5, indices, scores, &found));
    CHECK(found == 2 && indices[0] + indices[1] == 1 && scores[0] >= scores[1]);
    REQUIRE_OK(coamd_model_embed_motions(model, clips, 2, COAMD_EMBEDDING_FUSED, embeddings, 2 * embed));
    REQUIRE_OK(coamd_model_embed_texts(model, &query, 1, embeddings + 2 * embed, embed));
    for (i = 0; i < found; ++i) {
      double cosine = 0;
      for (d = 0; d < embed; ++d) cosine += (double)embeddings[2 * embed + d] * embeddings[indices[i] * embed + d];
      CHECK(fabs(cosine - scores[i]) < 1e-4);
    }
  }
  free(embeddings);

  /* Files: what coamd_motion_read reads back is the motion. */
  snprintf(path, sizeof path, "%s/walk.npy", out_dir);
  CHECK_OK(coamd_motion_write_npy(first[0], path));
  CHECK(starts_with(path, "\x93NUMPY") && file_size(path) > 40 * COAMD_JOINTS * 3 * 4);
  REQUIRE_OK(coamd_motion_read(path, NULL, &read_back));
  CHECK(same_motion(first[0], read_back));
  snprintf(path, sizeof path, "%s/walk.bvh", out_dir);
  CHECK_OK(coamd_motion_write_bvh(first[0], path));
  CHECK(starts_with(path, "HIERARCHY"));
  snprintf(path, sizeof path, "%s/walk.gif", out_dir);
  CHECK_OK(coamd_motion_write_gif(first[0], path, "a person walks forward"));
  CHECK(starts_with(path, "GIF89a"));
  /* A directory where the file's parent should be: an I/O error naming the path, nothing written. */
  snprintf(path, sizeof path, "%s/walk.npy/inside.npy", out_dir);
  CHECK_STATUS(coamd_motion_write_npy(first[0], path), COAMD_IO_ERROR, "walk.npy");
  CHECK(file_size(path) == -1);

  for (i = 0; i < 2; ++i) {
    coamd_motion_free(first[i]);
    coamd_motion_free(again[i]);
    coamd_motion_free(other[i]);
  }
  coamd_motion_free(unguided);
  coamd_motion_free(raw);
  coamd_motion_free(edited);
  coamd_motion_free(short_motion);
  coamd_motion_free(read_back);
  coamd_model_free(model);
  coamd_context_free(ctx);
  return c_check_exit("test_capi_model");
}
