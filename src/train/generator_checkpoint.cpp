#include "train/generator_checkpoint.h"

#include "train/checkpoint.h"

namespace coamd::train {

void describe_generator(io::Safetensors& f, const models::Generator& generator) {
  f.metadata["format"] = kGeneratorFormat;
  f.metadata["config"] = generator.config().to_json();
}

void save_generator(Context& ctx, const std::string& path, const models::Generator& generator) {
  save_model(ctx, path, generator.params(), [&](io::Safetensors& f) { describe_generator(f, generator); });
}

GeneratorCheckpoint read_generator_checkpoint(const std::string& path) {
  GeneratorCheckpoint c;
  c.file = read_checkpoint(path, kGeneratorFormat, "a generator checkpoint");
  c.config = models::GeneratorConfig::from_json(c.file.meta("config"));
  c.config.check();
  return c;
}

std::unique_ptr<models::Generator> load_generator(Context& ctx, const GeneratorCheckpoint& c, bool ema) {
  auto generator = std::make_unique<models::Generator>(ctx, c.config, 0);
  load_params(ctx, c.file, generator->params(), generator->params().flat_params(),
              ema && has_ema(c.file) ? kEmaPrefix : "");
  return generator;
}

}  // namespace coamd::train
