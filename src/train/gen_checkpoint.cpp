#include "train/gen_checkpoint.h"

#include <nlohmann/json.hpp>

#include "io/json_fields.h"
#include "runtime/error.h"
#include "train/checkpoint.h"

namespace coamd::train {
namespace {

nlohmann::json source_json(const FrozenSource& s, const char* width) {
  return {{"path", s.path}, {"digest", s.digest}, {width, s.width}};
}

FrozenSource source_from(const nlohmann::json& j, const char* width, const std::string& what) {
  return {io::json_field<std::string>(j, "path", what), io::json_field<std::string>(j, "digest", what),
          io::json_field<int>(j, width, what)};
}

}  // namespace

void describe_generator(io::Safetensors& f, const GenCheckpoint& c) {
  f.metadata["format"] = kGenFormat;
  f.metadata["config"] = c.config.to_json();
  if (c.has_length_predictor) f.metadata["length_predictor"] = c.length_predictor.to_json();
  f.metadata["ae"] = source_json(c.ae, "latent").dump();
  f.metadata["text_encoder"] = source_json(c.text_encoder, "embed").dump();
  f.metadata["max_tokens"] = std::to_string(c.max_tokens);
  f.metadata["max_frames"] = std::to_string(c.max_frames);
}

void save_generator(Context& ctx, const std::string& path, const models::Generator& generator,
                    GenCheckpoint parts) {
  parts.config = generator.config();
  save_model(ctx, path, generator.params(), [&](io::Safetensors& f) { describe_generator(f, parts); });
}

GenCheckpoint read_gen_checkpoint(const std::string& path) { return gen_checkpoint(io::read_safetensors(path)); }

GenCheckpoint gen_checkpoint(io::Safetensors file) {
  GenCheckpoint c;
  c.file = check_checkpoint(std::move(file), kGenFormat, "a generator checkpoint");
  const std::string& path = c.file.source();
  c.config = models::GeneratorConfig::from_json(c.file.meta("config"));
  c.has_length_predictor = c.file.metadata.count("length_predictor") != 0;
  if (c.has_length_predictor)
    c.length_predictor = models::LengthPredictorConfig::from_json(c.file.meta("length_predictor"));
  try {
    c.ae = source_from(nlohmann::json::parse(c.file.meta("ae")), "latent", "ae");
    c.text_encoder = source_from(nlohmann::json::parse(c.file.meta("text_encoder")), "embed", "text_encoder");
    c.max_tokens = std::stoi(c.file.meta("max_tokens"));
    c.max_frames = std::stoi(c.file.meta("max_frames"));
  } catch (const std::exception& e) {
    fail(Status::format_error, "'" + path + "': ae, text_encoder, max_tokens or max_frames metadata: " + e.what());
  }
  const auto& t = c.config.transformer;
  if (c.ae.width != t.channels || c.text_encoder.width != t.condition ||
      (c.has_length_predictor && c.length_predictor.input != t.condition))
    fail(Status::format_error, "'" + path + "': the generator's widths (latent " + std::to_string(t.channels) +
                                   ", text " + std::to_string(t.condition) + ") disagree with its sources'");
  return c;
}

std::unique_ptr<models::Generator> load_generator(Context& ctx, const GenCheckpoint& c, bool ema) {
  auto g = std::make_unique<models::Generator>(ctx, c.config, 0);
  load_params(ctx, c.file, g->params(), g->params().flat_params(), ema && has_ema(c.file) ? kEmaPrefix : "");
  return g;
}

std::unique_ptr<models::LengthPredictor> load_length_predictor(Context& ctx, const GenCheckpoint& c, bool ema) {
  require(c.has_length_predictor, "'" + c.file.source() + "' has no length predictor");
  auto p = std::make_unique<models::LengthPredictor>(ctx, c.length_predictor, 0);
  const std::string prefix = std::string(ema && has_ema(c.file) ? kEmaPrefix : "") + kLengthPrefix;
  load_params(ctx, c.file, p->params(), p->params().flat_params(), prefix);
  return p;
}

}  // namespace coamd::train
