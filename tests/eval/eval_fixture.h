// The fixture of the evaluation command tests (eval generation, eval edit): a tiny procedural set,
// a bundle of tiny random networks and a tiny random evaluator, made once per test process.
#pragma once

#include <filesystem>
#include <string>

#include "../models/model_test.h"
#include "data/motion_split.h"
#include "data/synth.h"
#include "eval/generation_eval.h"
#include "scratch.h"
#include "train/ae_checkpoint.h"
#include "train/evaluator_checkpoint.h"
#include "train/gen_checkpoint.h"
#include "train/mar_checkpoint.h"

namespace coamd::test {

constexpr int kPadTo = 48;  // the evaluator's training length: the synth clips' longest

// The synth set (test split: 9 clips of 40-48 frames), a bundle of tiny random networks
// (the generator's parameters random, so that its velocity is not its init's zero) and a tiny
// random evaluator, all sharing the dataset's statistics.
struct Fixture {
  ScratchDir dir{"eval-commands"};
  std::string data, bundle, evaluator;
  Fixture() {
    namespace fs = std::filesystem;
    data::SynthDatasetOptions o;
    o.out = data = (dir.path() / "synth").string();
    o.clips = 60;
    o.seed = 4;
    o.clip.min_frames = 40;
    o.clip.max_frames = 48;
    data::write_synth_dataset(o);
    const data::NormStats stats = data::dataset_stats(data::load_motion_split(data, "train", 0));
    bundle = (dir.path() / "bundle").string();
    fs::create_directories(bundle);
    const uint64_t seed = 77;
    models::Autoencoder ae(ctx(), models::AeConfig::preset("tiny"), seed);
    models::Recognizer mar(ctx(), models::MarConfig::preset("tiny"),
                           text::Vocabulary::build({"a person walks forward", "a person jumps"}, nullptr), seed + 1);
    models::Generator generator(ctx(), models::GeneratorConfig::preset("tiny"), seed + 2);
    upload(ctx(), generator.params().flat_params(), to_floats(random_params(generator.params(), seed + 3)));
    train::save_autoencoder(ctx(), bundle + "/ae.safetensors", ae, stats);
    train::save_recognizer(ctx(), bundle + "/recognizer.safetensors", mar, stats, {});
    train::GenCheckpoint parts;
    parts.ae = {"ae.safetensors", "", generator.config().transformer.channels};
    parts.text_encoder = {"recognizer.safetensors", "", generator.config().transformer.condition};
    train::save_generator(ctx(), bundle + "/generator.safetensors", generator, parts);
    const models::Evaluator e(ctx(), models::EvaluatorConfig::preset("tiny"), seed + 4);
    evaluator = (dir.path() / "evaluator.safetensors").string();
    train::save_evaluator(ctx(), evaluator, e, stats, text::WordVectors(e.config().word), kPadTo);
  }
};

inline Fixture& fixture() {
  static Fixture f;
  return f;
}

inline eval::GenerationEvalOptions fast_options() {
  eval::GenerationEvalOptions o;
  o.data_dir = fixture().data;
  o.evaluator = fixture().evaluator;
  o.bundle = generate::bundle_in(fixture().bundle);
  o.repeats = 2;
  o.batch = 4;
  o.seed = 5;
  o.generation.steps = 2;
  o.generation.flow.steps = 2;
  return o;
}

}  // namespace coamd::test
