// Writes a tiny random model bundle (ae, recognizer, generator with a length predictor) into a
// directory, for the C API and Python tests: `make_tiny_bundle DIR [SEED]`. The networks are the
// generate tests' tiny presets with random parameters (the generator's drawn so that its velocity is
// not the zero of its init): they test the plumbing, not the quality of a motion.
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>

#include "../../models/model_test.h"
#include "data/normalization.h"
#include "models/autoencoder.h"
#include "models/generator.h"
#include "models/length_predictor.h"
#include "models/recognizer.h"
#include "train/ae_checkpoint.h"
#include "train/checkpoint.h"
#include "train/gen_checkpoint.h"
#include "train/mar_checkpoint.h"

namespace {

using namespace coamd;

data::NormStats random_stats(uint64_t seed, int dims) {
  data::NormStats s;
  s.mean = test::to_floats(test::random_vec(dims, seed, -0.5, 0.5));
  s.std = test::to_floats(test::random_vec(dims, seed + 1, 0.5, 1.5));
  s.frames = 100;
  return s;
}

void write_bundle(const std::filesystem::path& dir, uint64_t seed) {
  Context& ctx = test::ctx();
  const std::vector<std::string> classes = {"walk forward", "jump up", "wave a hand"};
  const std::vector<std::string> captions = {"a person walks forward", "a person jumps up", "someone waves a hand"};
  std::filesystem::create_directories(dir);
  const data::NormStats ae_stats = random_stats(seed, 66), mar_stats = random_stats(seed + 7, 66);
  models::Autoencoder ae(ctx, models::AeConfig::preset("tiny"), seed + 1);
  std::vector<std::string> words = captions;
  words.insert(words.end(), classes.begin(), classes.end());
  models::Recognizer mar(ctx, models::MarConfig::preset("tiny"), text::Vocabulary::build(words, nullptr), seed + 2);
  models::Generator generator(ctx, models::GeneratorConfig::preset("tiny"), seed + 3);
  upload(ctx, generator.params().flat_params(), test::to_floats(test::random_params(generator.params(), seed + 4)));
  train::save_autoencoder(ctx, (dir / "ae.safetensors").string(), ae, ae_stats);
  train::save_recognizer(ctx, (dir / "recognizer.safetensors").string(), mar, mar_stats, classes);

  train::GenCheckpoint parts;
  parts.config = generator.config();
  const int condition = parts.config.transformer.condition;
  parts.ae = {"ae.safetensors", "", parts.config.transformer.channels};
  parts.text_encoder = {"recognizer.safetensors", "", condition};
  parts.has_length_predictor = true;
  parts.length_predictor.input = condition;
  parts.length_predictor.hidden = {16, 8};
  parts.length_predictor.classes = parts.max_tokens + 1;
  models::LengthPredictor lengths(ctx, parts.length_predictor, seed + 5);
  train::save_model(ctx, (dir / "generator.safetensors").string(), generator.params(), [&](io::Safetensors& f) {
    train::describe_generator(f, parts);
    train::put_params(ctx, f, lengths.params(), lengths.params().flat_params(), train::kLengthPrefix);
  });
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: make_tiny_bundle DIR [SEED]\n");
    return 2;
  }
  try {
    write_bundle(argv[1], argc == 3 ? std::strtoull(argv[2], nullptr, 10) : 1);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_tiny_bundle: %s\n", e.what());
    return 1;
  }
  std::printf("wrote a tiny model bundle to %s\n", argv[1]);
  return 0;
}
