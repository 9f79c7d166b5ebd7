#include "train/evaluator_checkpoint.h"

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
                    const data::NormStats& stats, const text::WordVectors& words) {
  save_model(ctx, path, evaluator.params(), [&](io::Safetensors& f) { describe_evaluator(f, evaluator, stats, words); });
}

EvaluatorCheckpoint read_evaluator_checkpoint(const std::string& path) {
  io::Safetensors file = check_checkpoint(io::read_safetensors(path), kEvaluatorFormat, "an evaluator checkpoint");
  EvaluatorCheckpoint c{models::EvaluatorConfig::from_json(file.meta("config")), read_stats(file),
                        text::WordVectors::read(file), std::move(file)};
  const auto mismatch = [&](const std::string& what, int have, int want) {
    fail(Status::format_error, "'" + path + "': " + what + " has " + std::to_string(have) + " dims, the model " +
                                   std::to_string(want));
  };
  if (c.stats.dims() != c.config.motion_dim) mismatch("normalization", c.stats.dims(), c.config.motion_dim);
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
