// C API: model bundles, generation, editing, recognition and embeddings. Each call checks its
// arguments, then runs what the CLI's command runs (generate/pipeline.h, generate/edit.h,
// eval/recognition.h) under the context's lock.
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "capi/capi.h"
#include "data/skeleton.h"
#include "eval/recognition.h"
#include "generate/edit.h"
#include "generate/pipeline.h"

using namespace coamd;
using namespace coamd::capi;

namespace {

const char* const kEditModes[] = {"inpaint", "outpaint", "prefix", "suffix"};

template <class Model>
Model& checked(Model* model) {
  return live(model, "model");
}

std::string indexed(const char* what, int i) { return std::string(what) + "[" + std::to_string(i) + "]"; }

std::vector<std::string> texts_of(const char* const* texts, int count, const char* what) {
  require_not_null(texts, what);
  std::vector<std::string> out;
  for (int i = 0; i < count; ++i) out.push_back(required_text(texts[i], indexed(what, i)));
  return out;
}

// The C options as the loop takes them. Steps are bounded so that a stray value (an uninitialised
// struct, say) is an error rather than hours of work.
generate::GenerateOptions options_of(const coamd_generate_options* given) {
  const coamd_generate_options o = given ? *given : coamd_generate_options_default();
  require(o.steps >= 1 && o.steps <= 1000, "options.steps is " + std::to_string(o.steps) + "; give 1 to 1000");
  require(o.ode_steps >= 1 && o.ode_steps <= 1000,
          "options.ode_steps is " + std::to_string(o.ode_steps) + "; give 1 to 1000");
  const int ode = enum_value(o.ode), weights = enum_value(o.weights);
  require(ode == COAMD_ODE_EULER || ode == COAMD_ODE_HEUN,
          "options.ode is " + std::to_string(ode) + "; give COAMD_ODE_EULER or COAMD_ODE_HEUN");
  require(!std::isinf(o.cfg_scale), "options.cfg_scale is infinite; give a finite scale or NaN (the model's own)");
  require(std::isfinite(o.gamma), "options.gamma is not finite");
  require(o.guidance == 0 || o.guidance == 1, "options.guidance is " + std::to_string(o.guidance) + "; give 0 or 1");
  require(o.guidance_once == 0 || o.guidance_once == 1,
          "options.guidance_once is " + std::to_string(o.guidance_once) + "; give 0 or 1");
  require(o.cleanup == 0 || o.cleanup == 1, "options.cleanup is " + std::to_string(o.cleanup) + "; give 0 or 1");
  require(weights == COAMD_GUIDANCE_JBM || weights == COAMD_GUIDANCE_JOINT_ONLY,
          "options.weights is " + std::to_string(weights) +
              "; give COAMD_GUIDANCE_JBM or COAMD_GUIDANCE_JOINT_ONLY");
  generate::GenerateOptions out;
  out.seed = o.seed;
  out.steps = o.steps;
  out.flow.steps = o.ode_steps;
  out.flow.solver = ode == COAMD_ODE_HEUN ? models::OdeSolver::heun : models::OdeSolver::euler;
  out.flow.guidance_scale = o.cfg_scale;
  out.guidance = o.guidance == 1;
  out.cleanup = o.cleanup == 1;
  out.gamma = o.gamma;
  if (weights == COAMD_GUIDANCE_JOINT_ONLY) out.weights = models::GuidanceWeights::joint_only();
  out.guidance_at_end = o.guidance_once == 1;
  return out;
}

std::unique_ptr<coamd_model> load(coamd_context* ctx, const generate::BundleFiles& files) {
  live(ctx, "ctx");
  auto handle = std::make_unique<coamd_model>();
  handle->owner = ctx;
  std::lock_guard<std::mutex> lock(ctx->lock);
  handle->loaded = generate::load_bundle(*ctx->context, files);
  return handle;
}

std::string path_or_default(const char* path) { return path ? path : ""; }

void require_room(size_t given, size_t needed, const char* what) {
  require(given >= needed, std::string(what) + " holds " + std::to_string(given) + " floats; " +
                               std::to_string(needed) + " are needed");
}

void copy_embeddings(const eval::Embeddings& e, float* out) { std::copy(e.values.begin(), e.values.end(), out); }

void copy_matches(const std::vector<eval::Match>& matches, int* indices, float* scores, int* found) {
  for (size_t i = 0; i < matches.size(); ++i) {
    indices[i] = matches[i].index;
    scores[i] = matches[i].score;
  }
  if (found != nullptr) *found = static_cast<int>(matches.size());
}

// The caller's motions[count], each checked as a recognizer input and named motions[i].
std::vector<const data::Motion*> recognizer_motions(const coamd_model& m, const coamd_motion* const* motions,
                                                    int count) {
  require_not_null(motions, "motions");
  const auto& c = m.loaded.mar_checkpoint;
  std::vector<const data::Motion*> clips;
  for (int i = 0; i < count; ++i) {
    live(motions[i], indexed("motions", i));
    eval::check_recognizer_motion(motions[i]->motion, c.config.joints, eval::recognizer_max_frames(c),
                                  indexed("motions", i));
    clips.push_back(&motions[i]->motion);
  }
  return clips;
}

}  // namespace

extern "C" {

coamd_status coamd_has_default_model(int* has) {
  return guarded([&] {
    require_not_null(has, "has");
    *has = generate::has_default_bundle() ? 1 : 0;
  });
}

coamd_status coamd_model_init(coamd_context* ctx, const char* bundle_dir, coamd_model** out) {
  return guarded([&] {
    require_not_null(out, "out");
    *out = nullptr;
    const std::string dir = path_or_default(bundle_dir);
    *out = Handles<coamd_model>::adopt(load(ctx, dir.empty() ? generate::BundleFiles{} : generate::bundle_in(dir)));
  });
}

coamd_status coamd_model_init_files(coamd_context* ctx, const char* ae, const char* recognizer,
                                    const char* generator, coamd_model** out) {
  return guarded([&] {
    require_not_null(out, "out");
    *out = nullptr;
    *out = Handles<coamd_model>::adopt(
        load(ctx, {path_or_default(ae), path_or_default(recognizer), path_or_default(generator)}));
  });
}

// A model freed twice, or a pointer that is not one, is ignored (there is no status to return).
void coamd_model_free(coamd_model* model) {
  if (!Handles<coamd_model>::forget(model)) return;
  std::lock_guard<std::mutex> lock(model->owner->lock);  // its device buffers go back to the context
  delete model;
}

coamd_status coamd_model_has_length_predictor(const coamd_model* model, int* has) {
  return guarded([&] {
    checked(model);
    require_not_null(has, "has");
    *has = model->loaded.length_predictor ? 1 : 0;
  });
}

coamd_status coamd_model_embedding_size(const coamd_model* model, int* size) {
  return guarded([&] {
    checked(model);
    require_not_null(size, "size");
    *size = model->loaded.mar_checkpoint.config.embed;
  });
}

coamd_status coamd_model_class_count(const coamd_model* model, int* count) {
  return guarded([&] {
    checked(model);
    require_not_null(count, "count");
    *count = static_cast<int>(model->loaded.mar_checkpoint.classes.size());
  });
}

coamd_status coamd_model_class_name(const coamd_model* model, int index, char* buf, size_t size, size_t* needed) {
  return guarded([&] {
    checked(model);
    const auto& classes = model->loaded.mar_checkpoint.classes;
    require(index >= 0 && index < static_cast<int>(classes.size()),
            "class index " + std::to_string(index) + " is outside 0 to " + std::to_string(int(classes.size()) - 1));
    copy_string(classes[index], buf, size, needed);
  });
}

coamd_generate_options coamd_generate_options_default(void) {
  const generate::GenerateOptions d;
  coamd_generate_options o;
  o.seed = static_cast<unsigned int>(d.seed);
  o.steps = d.steps;
  o.ode_steps = d.flow.steps;
  o.ode = d.flow.solver == models::OdeSolver::heun ? COAMD_ODE_HEUN : COAMD_ODE_EULER;
  o.cfg_scale = d.flow.guidance_scale;
  o.guidance = d.guidance ? 1 : 0;
  o.gamma = d.gamma;
  o.weights = COAMD_GUIDANCE_JBM;
  o.guidance_once = d.guidance_at_end ? 1 : 0;
  o.cleanup = d.cleanup ? 1 : 0;
  return o;
}

coamd_status coamd_model_generate(coamd_model* model, const char* const* texts, const int* frames, int count,
                                  const coamd_generate_options* options, coamd_motion** motions) {
  return guarded([&] {
    require_not_null(motions, "motions");
    require(count >= 1, "count is " + std::to_string(count) + "; give at least one text");
    for (int i = 0; i < count; ++i) motions[i] = nullptr;
    coamd_model& m = checked(model);
    const auto prompts = texts_of(texts, count, "texts");
    std::vector<int> lengths(count, 0);
    for (int i = 0; frames != nullptr && i < count; ++i) {
      require(frames[i] == 0 || (frames[i] >= 4 && frames[i] <= COAMD_MAX_FRAMES),
              indexed("frames", i) + " is " + std::to_string(frames[i]) + "; give 0 (the length predictor's) or 4 to " +
                  std::to_string(COAMD_MAX_FRAMES));
      lengths[i] = frames[i];
    }
    const auto o = options_of(options);
    std::lock_guard<std::mutex> lock(m.owner->lock);
    Context& ctx = *m.owner->context;
    const auto requests = generate::text_requests(ctx, m.loaded, prompts, lengths, o.seed);
    const auto samples = generate::generate(ctx, m.loaded.models(), requests, o);
    std::vector<std::unique_ptr<coamd_motion>> made;
    for (const auto& s : samples) made.push_back(std::make_unique<coamd_motion>(coamd_motion{s.motion}));
    for (int i = 0; i < count; ++i) motions[i] = Handles<coamd_motion>::adopt(std::move(made[i]));
  });
}

coamd_status coamd_model_edit(coamd_model* model, const coamd_motion* motion, const char* text, coamd_edit_mode mode,
                              const char* ranges, const coamd_generate_options* options, coamd_motion** out) {
  return guarded([&] {
    require_not_null(out, "out");
    *out = nullptr;
    coamd_model& m = checked(model);
    live(motion, "motion");
    const std::string prompt = required_text(text, "text");
    std::string mode_name, range_text;
    const int edit_mode = enum_value(mode);
    if (edit_mode == COAMD_EDIT_RANGES) {
      range_text = required_text(ranges, "ranges");
    } else {
      require(edit_mode >= COAMD_EDIT_INPAINT && edit_mode <= COAMD_EDIT_SUFFIX,
              "mode is " + std::to_string(edit_mode) + "; give a coamd_edit_mode");
      require(ranges == nullptr, "ranges must be NULL unless mode is COAMD_EDIT_RANGES");
      mode_name = kEditModes[edit_mode];
    }
    const auto edited = generate::edit_region(motion->motion, mode_name, range_text, data::smpl22().fps);
    const auto o = options_of(options);
    std::lock_guard<std::mutex> lock(m.owner->lock);
    auto r = generate::edit_motion(*m.owner->context, m.loaded.models(), motion->motion, prompt, edited, o);
    *out = Handles<coamd_motion>::adopt(std::make_unique<coamd_motion>(coamd_motion{std::move(r.motion)}));
  });
}

coamd_status coamd_model_recognize(coamd_model* model, const coamd_motion* motion, const char* const* labels,
                                   int label_count, int top, int* indices, float* scores, int* found) {
  return guarded([&] {
    if (found != nullptr) *found = 0;
    coamd_model& m = checked(model);
    live(motion, "motion");
    require_not_null(indices, "indices");
    require_not_null(scores, "scores");
    require(top >= 1, "top is " + std::to_string(top) + "; give at least 1");
    require(label_count >= 0, "label_count is negative");
    require((labels == nullptr) == (label_count == 0),
            "give labels with label_count > 0, or NULL and 0 for the model's classes");
    const auto names = label_count ? texts_of(labels, label_count, "labels") : std::vector<std::string>{};
    std::lock_guard<std::mutex> lock(m.owner->lock);
    copy_matches(eval::recognize(*m.owner->context, *m.loaded.mar, m.loaded.mar_checkpoint, motion->motion, names, top),
                 indices, scores, found);
  });
}

coamd_status coamd_model_retrieve(coamd_model* model, const char* text, const coamd_motion* const* motions,
                                  int count, int top, int* indices, float* scores, int* found) {
  return guarded([&] {
    if (found != nullptr) *found = 0;
    coamd_model& m = checked(model);
    const std::string query = required_text(text, "text");
    require(count >= 1, "count is " + std::to_string(count) + "; give at least one motion");
    const auto clips = recognizer_motions(m, motions, count);
    require_not_null(indices, "indices");
    require_not_null(scores, "scores");
    require(top >= 1, "top is " + std::to_string(top) + "; give at least 1");
    std::lock_guard<std::mutex> lock(m.owner->lock);
    copy_matches(eval::retrieve_motions(*m.owner->context, *m.loaded.mar, m.loaded.mar_checkpoint, query, clips, top),
                 indices, scores, found);
  });
}

coamd_status coamd_model_embed_texts(coamd_model* model, const char* const* texts, int count, float* out,
                                     size_t out_count) {
  return guarded([&] {
    coamd_model& m = checked(model);
    require(count >= 1, "count is " + std::to_string(count) + "; give at least one text");
    const auto t = texts_of(texts, count, "texts");
    require_not_null(out, "out");
    require_room(out_count, size_t(count) * m.loaded.mar_checkpoint.config.embed, "out");
    std::lock_guard<std::mutex> lock(m.owner->lock);
    copy_embeddings(eval::embed_texts(*m.owner->context, *m.loaded.mar, t), out);
  });
}

coamd_status coamd_model_embed_motions(coamd_model* model, const coamd_motion* const* motions, int count,
                                       coamd_embedding which, float* out, size_t out_count) {
  return guarded([&] {
    coamd_model& m = checked(model);
    require(count >= 1, "count is " + std::to_string(count) + "; give at least one motion");
    const int embedding = enum_value(which);
    require(embedding >= COAMD_EMBEDDING_FUSED && embedding <= COAMD_EMBEDDING_MOTION,
            "which is " + std::to_string(embedding) + "; give a coamd_embedding");
    const auto& c = m.loaded.mar_checkpoint;
    const auto clips = recognizer_motions(m, motions, count);
    require_not_null(out, "out");
    require_room(out_count, size_t(count) * c.config.embed, "out");
    std::lock_guard<std::mutex> lock(m.owner->lock);
    copy_embeddings(eval::embed_motions(*m.owner->context, *m.loaded.mar, c.stats, clips,
                                        static_cast<models::MarEmbedding>(which)),
                    out);
  });
}

}  // extern "C"
