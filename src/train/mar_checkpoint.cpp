#include "train/mar_checkpoint.h"

#include <nlohmann/json.hpp>

#include "io/json_fields.h"
#include "runtime/error.h"
#include "train/checkpoint.h"

namespace coamd::train {

void describe_recognizer(Context& ctx, io::Safetensors& f, models::Recognizer& mar, const data::NormStats& stats,
                         const std::vector<std::string>& classes) {
  f.metadata["format"] = kMarFormat;
  f.metadata["config"] = mar.config().to_json();
  put_stats(f, stats);
  f.metadata["vocabulary"] = mar.vocabulary().to_json();
  f.metadata["classes"] = nlohmann::json(classes).dump();
  if (!mar.frozen_params().entries().empty())
    put_params(ctx, f, mar.frozen_params(), mar.frozen_params().flat_params());
}

void save_recognizer(Context& ctx, const std::string& path, models::Recognizer& mar,
                     const data::NormStats& stats, const std::vector<std::string>& classes, int max_frames) {
  save_model(ctx, path, mar.params(), [&](io::Safetensors& f) {
    describe_recognizer(ctx, f, mar, stats, classes);
    f.metadata["train.options"] = nlohmann::json{{"max_frames", max_frames}}.dump();
  });
}

MarCheckpoint read_mar_checkpoint(const std::string& path) { return mar_checkpoint(io::read_safetensors(path)); }

MarCheckpoint mar_checkpoint(io::Safetensors file) {
  MarCheckpoint c;
  c.file = check_checkpoint(std::move(file), kMarFormat, "a recognizer checkpoint");
  const std::string& path = c.file.source();
  c.config = models::MarConfig::from_json(c.file.meta("config"));
  c.stats = read_stats(c.file, c.config.dims());
  c.vocabulary = text::Vocabulary::from_json(c.file.meta("vocabulary"));
  try {
    c.classes = nlohmann::json::parse(c.file.meta("classes")).get<std::vector<std::string>>();
    c.max_frames = io::json_field(nlohmann::json::parse(c.file.meta("train.options")), "max_frames", c.max_frames,
                                  "'" + path + "': train.options");
  } catch (const nlohmann::json::exception& e) {
    fail(Status::format_error, "'" + path + "': classes or train.options: " + e.what());
  }
  return c;
}

std::unique_ptr<models::Recognizer> load_recognizer(Context& ctx, const MarCheckpoint& c, bool ema) {
  auto mar = std::make_unique<models::Recognizer>(ctx, c.config, c.vocabulary, 0);
  load_params(ctx, c.file, mar->params(), mar->params().flat_params(), ema && has_ema(c.file) ? kEmaPrefix : "");
  if (!mar->frozen_params().entries().empty())
    load_params(ctx, c.file, mar->frozen_params(), mar->frozen_params().flat_params());
  if (!c.classes.empty()) mar->set_class_texts(c.classes);
  return mar;
}

}  // namespace coamd::train
