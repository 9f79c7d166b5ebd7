#include "train/evaluator_checkpoint.h"

#include <nlohmann/json.hpp>

#include "io/json_fields.h"
#include "runtime/error.h"
#include "train/checkpoint.h"

namespace coamd::train {

void describe_evaluator(io::Safetensors& f, const models::Evaluator& evaluator, const data::NormStats& stats,
                        const text::WordVectors& words) {
  f.metadata["format"] = kEvaluatorFormat;
  f.metadata["config"] = evaluator.config().to_json();
  put_stats(f, stats);
  words.put(f);
}

void save_evaluator(Context& ctx, const std::string& path, const models::Evaluator& evaluator,
                    const data::NormStats& stats, const text::WordVectors& words, int max_frames) {
  save_model(ctx, path, evaluator.params(), [&](io::Safetensors& f) {
    describe_evaluator(f, evaluator, stats, words);
    f.metadata["train.options"] = nlohmann::json{{"max_frames", max_frames}}.dump();
  });
}

EvaluatorCheckpoint read_evaluator_checkpoint(const std::string& path) {
  EvaluatorCheckpoint c;
  c.file = check_checkpoint(io::read_safetensors(path), kEvaluatorFormat, "an evaluator checkpoint");
  c.config = models::EvaluatorConfig::from_json(c.file.meta("config"));
  c.stats = read_stats(c.file, c.config.motion_dim);
  c.words = text::WordVectors::read(c.file);
  const auto mismatch = [&](const std::string& what, int have, int want) {
    fail(Status::format_error, "'" + path + "': " + what + " has " + std::to_string(have) + " dims, the model " +
                                   std::to_string(want));
  };
  try {
    c.max_frames = io::json_field(nlohmann::json::parse(c.file.meta("train.options")), "max_frames", c.max_frames,
                                  "'" + path + "': train.options");
  } catch (const nlohmann::json::exception& e) {
    fail(Status::format_error, "'" + path + "': train.options: " + e.what());
  }
  if (c.max_frames < 1 || c.max_frames % models::EvaluatorConfig::kUnitLength != 0)
    fail(Status::format_error, "'" + path + "': train.options' max_frames " + std::to_string(c.max_frames) +
                                   " is not a positive multiple of 4");
  if (c.words.dim() != c.config.word) mismatch("word_vectors", c.words.dim(), c.config.word);
  if (c.config.pos != text::kPosClasses) mismatch("the POS one-hot", text::kPosClasses, c.config.pos);
  return c;
}

std::unique_ptr<models::Evaluator> load_evaluator(Context& ctx, const EvaluatorCheckpoint& c, bool ema) {
  auto evaluator = std::make_unique<models::Evaluator>(ctx, c.config, 0);
  load_params(ctx, c.file, evaluator->params(), evaluator->params().flat_params(),
              ema && has_ema(c.file) ? kEmaPrefix : "");
  return evaluator;
}

}  // namespace coamd::train
