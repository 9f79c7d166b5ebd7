#include "random_checkpoints.h"

#include <vector>

#include "data/motion_split.h"
#include "io/safetensors.h"
#include "models/autoencoder.h"
#include "models/recognizer.h"
#include "op_test.h"
#include "train/ae_checkpoint.h"
#include "train/checkpoint.h"
#include "train/mar_checkpoint.h"

namespace coamd::test {

std::string save_random_autoencoder(const std::string& data_dir, const std::string& path, uint64_t seed,
                                    const std::string& preset) {
  const data::Dataset d = data::load_motion_split(data_dir, "train", 0);
  models::Autoencoder ae(ctx(), models::AeConfig::preset(preset), seed);
  io::Safetensors f;
  f.metadata["format"] = train::kAeFormat;
  f.metadata["config"] = ae.config().to_json();
  train::put_stats(f, data::dataset_stats(d));
  train::put_params(ctx(), f, ae.params(), ae.params().flat_params());
  train::write_checkpoint(path, f);
  return path;
}

std::string save_random_recognizer(const std::string& data_dir, const std::string& path, const std::string& preset) {
  const data::Dataset d = data::load_motion_split(data_dir, "train", 0);
  std::vector<std::string> captions;
  for (const data::Entry& e : d.entries)
    for (const data::Caption& c : e.captions) captions.push_back(c.text);
  models::Recognizer mar(ctx(), models::MarConfig::preset(preset), text::Vocabulary::build(captions, nullptr), 4);
  io::Safetensors f;
  train::describe_recognizer(ctx(), f, mar, data::dataset_stats(d), {});
  train::put_params(ctx(), f, mar.params(), mar.params().flat_params());
  f.metadata["train.options"] = "{}";
  train::write_checkpoint(path, f);
  return path;
}

}  // namespace coamd::test
