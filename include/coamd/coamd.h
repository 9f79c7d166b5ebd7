/* coamd C API: the surface for other languages (C89, usable from any FFI). Opaque handles with
 * _init / _free pairs; every function returns a coamd_status and never aborts or lets an exception
 * out. After a failure, coamd_last_error() returns the message of the calling thread's last failed
 * call (file, tensor, OpenCL call, build log), and every output handle is set to NULL.
 *
 * Objects: a coamd_context is one OpenCL device; a coamd_model (the autoencoder, recognizer,
 * generator and length predictor of a model bundle) lives on one context; a coamd_motion is host
 * data, joint positions [frames][22][3] in metres (Y up, SMPL-22 joint order, 20 frames/s).
 *
 * Ownership: every handle an _init or a model call gives out is the caller's, freed with its
 * _free (NULL is accepted). Every other output goes into buffers the caller provides: numbers
 * into arrays whose size in elements the call takes (too small is COAMD_INVALID_ARGUMENT);
 * strings NUL-terminated and truncated to the buffer, with `needed` (if not NULL) receiving the
 * size to allocate. The only pointer into the library's memory is coamd_motion_data's, valid
 * while its motion lives. Input arrays and strings are only read during the call.
 *
 * Thread safety: every call on a context or on a model of it takes the context's lock, so one
 * context may be used from any thread, but its calls run one at a time. For
 * parallel work give each thread its own context and model; contexts share nothing but the
 * read-only default model, the OpenCL platform and CLBlast's locked caches. Motions are immutable
 * once made and may be read by any thread. coamd_last_error() is per thread. Free a context's
 * models before the context, and free nothing while another thread uses it.
 * A handle given after its _free is COAMD_INVALID_ARGUMENT ("not a live handle") rather than a
 * use after free, where detectable: until a new handle of the same kind gets the same address.
 * Freeing twice is ignored, and freeing a context frees the models still on it. */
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

/* ---- models ------------------------------------------------------------------------------ */

typedef struct coamd_model coamd_model;

/* 1 in *has when this build of the library carries the default model (model/ in the source tree). */
COAMD_API coamd_status coamd_has_default_model(int* has);

/* Loads a model bundle onto ctx: the directory `coamd bundle` writes (ae.safetensors,
 * recognizer.safetensors, generator.safetensors), or the default model for NULL / "" (an
 * COAMD_IO_ERROR when the build has none). */
COAMD_API coamd_status coamd_model_init(coamd_context* ctx, const char* bundle_dir, coamd_model** out);
/* The same from three files; NULL / "" takes that part from the default model. */
COAMD_API coamd_status coamd_model_init_files(coamd_context* ctx, const char* ae, const char* recognizer,
                                    const char* generator, coamd_model** out);
COAMD_API void coamd_model_free(coamd_model* model);

/* 1 when the generator was trained with a length predictor (lengths of 0 frames draw from it). */
COAMD_API coamd_status coamd_model_has_length_predictor(const coamd_model* model, int* has);
/* The size E of the recognizer's embeddings (coamd_model_embed_*). */
COAMD_API coamd_status coamd_model_embedding_size(const coamd_model* model, int* size);
/* The recognizer's training classes: the default labels of coamd_model_recognize. */
COAMD_API coamd_status coamd_model_class_count(const coamd_model* model, int* count);
COAMD_API coamd_status coamd_model_class_name(const coamd_model* model, int index, char* buf, size_t size,
                                    size_t* needed);

/* ---- motions ----------------------------------------------------------------------------- */

#define COAMD_JOINTS 22
#define COAMD_FPS 20
#define COAMD_MAX_FRAMES 196 /* generation's longest: 10 s, 49 latent tokens of 4 frames */
#define COAMD_MAX_MOTION_FRAMES 1000000

typedef struct coamd_motion coamd_motion;

/* A motion copied from xyz[frames][joints][3] (metres). joints must be COAMD_JOINTS, frames 1 to
 * COAMD_MAX_MOTION_FRAMES; a NaN or Inf is COAMD_NUMERIC_ERROR naming its frame and joint. */
COAMD_API coamd_status coamd_motion_init(const float* xyz, int frames, int joints, coamd_motion** out);
/* A motion read from a .npy (T, 22, 3) in metres, or a .bvh (with a joint map file for a rig other
 * than coamd's own, else NULL). */
COAMD_API coamd_status coamd_motion_read(const char* path, const char* bvh_joint_map, coamd_motion** out);
COAMD_API void coamd_motion_free(coamd_motion* motion);

COAMD_API coamd_status coamd_motion_frames(const coamd_motion* motion, int* frames);
/* The motion's own values, frames * 22 * 3 floats owned by the motion: valid until it is freed. */
COAMD_API coamd_status coamd_motion_data(const coamd_motion* motion, const float** xyz);
/* The values copied into buf of `count` floats; `needed`, if not NULL, receives frames * 22 * 3.
 * buf may be NULL with count 0 to ask for the size only. */
COAMD_API coamd_status coamd_motion_copy(const coamd_motion* motion, float* buf, size_t count, size_t* needed);

/* Writes the motion atomically: .npy (frames, 22, 3) float32; BVH joint rotations on an SMPL-22
 * skeleton; an animated stick-figure GIF with an optional caption (NULL: none). */
COAMD_API coamd_status coamd_motion_write_npy(const coamd_motion* motion, const char* path);
COAMD_API coamd_status coamd_motion_write_bvh(const coamd_motion* motion, const char* path);
COAMD_API coamd_status coamd_motion_write_gif(const coamd_motion* motion, const char* path, const char* caption);

/* ---- generation and editing -------------------------------------------------------------- */

typedef enum coamd_ode_solver { COAMD_ODE_EULER = 0, COAMD_ODE_HEUN = 1 } coamd_ode_solver;

typedef enum coamd_guidance_weights {
  COAMD_GUIDANCE_JBM = 0,       /* 0.7 fused + 0.1 each stream (the paper's J+B+M) */
  COAMD_GUIDANCE_JOINT_ONLY = 1 /* the joint stream only (J) */
} coamd_guidance_weights;

typedef struct coamd_generate_options {
  unsigned int seed;         /* the same seed gives the same motion (and the CLI's --seed) */
  int steps;                 /* masked generation steps K, >= 1 (12) */
  int ode_steps;             /* flow ODE steps per prediction, >= 1 (16) */
  coamd_ode_solver ode;      /* (heun) */
  float cfg_scale;           /* classifier-free guidance scale s, finite; NaN (the default): the
                                model's own, its bundle's (coamd bundle --cfg), else 4.5 */
  int guidance;              /* 1: recognizer guidance, 0: none (1) */
  float gamma;               /* guidance step, finite (1.0) */
  coamd_guidance_weights weights; /* (JBM) */
  int guidance_once;         /* 1: guide once after the last step instead of every step (0) */
  int cleanup;               /* 1: bones to fixed lengths and planted feet pinned, as the CLI writes
                                motions; 0: the network's own joints (1). An edit's kept frames
                                are never changed. */
} coamd_generate_options;

/* The defaults of `coamd generate`. */
COAMD_API coamd_generate_options coamd_generate_options_default(void);

/* Generates count motions, one per text. frames[i] is motion i's length: 4 to COAMD_MAX_FRAMES
 * (rounded down to a multiple of 4), or 0 to draw it from the model's length predictor (6 s for a
 * model without one); frames NULL: 0 for all. options NULL: the defaults. Sample i's noise
 * depends on (seed, i). motions is the caller's array of count pointers; each receives a new
 * motion the caller frees with coamd_motion_free (all NULL on failure). */
COAMD_API coamd_status coamd_model_generate(coamd_model* model, const char* const* texts, const int* frames, int count,
                                  const coamd_generate_options* options, coamd_motion** motions);

typedef enum coamd_edit_mode {
  COAMD_EDIT_INPAINT = 0,  /* the middle half */
  COAMD_EDIT_OUTPAINT = 1, /* the first and last quarter */
  COAMD_EDIT_PREFIX = 2,   /* the first half given: the second regenerated */
  COAMD_EDIT_SUFFIX = 3,   /* the last half given: the first regenerated */
  COAMD_EDIT_RANGES = 4    /* the time ranges in `ranges`, e.g. "1.5s-3.0s,4s-5s" */
} coamd_edit_mode;

/* Regenerates part of motion (4 to COAMD_MAX_FRAMES + 3 frames) from text; the kept frames stay
 * bit-identical. ranges must be NULL unless mode is COAMD_EDIT_RANGES. *out receives a new
 * motion of the input's length, the caller's to free. */
COAMD_API coamd_status coamd_model_edit(coamd_model* model, const coamd_motion* motion, const char* text,
                              coamd_edit_mode mode, const char* ranges,
                              const coamd_generate_options* options, coamd_motion** out);

/* ---- recognition and embeddings ---------------------------------------------------------- */

/* The top label texts most similar to the motion (2 to the recognizer's longest frames, 196 or
 * more), best first: labels[label_count], or the model's classes for labels NULL and label_count
 * 0. indices[top] and scores[top] (caller buffers) receive the labels' indices and cosine
 * similarities; *found (may be NULL) the number filled, min(top, labels). */
COAMD_API coamd_status coamd_model_recognize(coamd_model* model, const coamd_motion* motion, const char* const* labels,
                                   int label_count, int top, int* indices, float* scores, int* found);

/* Text -> motion retrieval: the top motions[count] most similar to the text (each 2 to the
 * recognizer's longest frames), best first. indices[top] and scores[top] (caller buffers) receive
 * the motions' indices and cosine similarities; *found (may be NULL) the number filled,
 * min(top, count). */
COAMD_API coamd_status coamd_model_retrieve(coamd_model* model, const char* text, const coamd_motion* const* motions,
                                  int count, int top, int* indices, float* scores, int* found);

typedef enum coamd_embedding {
  COAMD_EMBEDDING_FUSED = 0, /* what recognition and retrieval use */
  COAMD_EMBEDDING_JOINT = 1,
  COAMD_EMBEDDING_BONE = 2,
  COAMD_EMBEDDING_MOTION = 3
} coamd_embedding;

/* Unit-length embeddings, row-major into out[count][E] (E: coamd_model_embedding_size); out_count
 * is out's size in floats, at least count * E. */
COAMD_API coamd_status coamd_model_embed_texts(coamd_model* model, const char* const* texts, int count, float* out,
                                     size_t out_count);
COAMD_API coamd_status coamd_model_embed_motions(coamd_model* model, const coamd_motion* const* motions, int count,
                                       coamd_embedding which, float* out, size_t out_count);

#ifdef __cplusplus
}
#endif

#endif /* COAMD_COAMD_H */
