#include "train/ae_checkpoint.h"

#include "runtime/error.h"
#include "train/checkpoint.h"

namespace coamd::train {

bool AeCheckpoint::has_ema() const { return train::has_ema(file); }

AeCheckpoint read_ae_checkpoint(const std::string& path) { return ae_checkpoint(io::read_safetensors(path)); }

AeCheckpoint ae_checkpoint(io::Safetensors file) {
  AeCheckpoint c;
  c.file = check_checkpoint(std::move(file), kAeFormat, "an autoencoder checkpoint");
  c.config = models::AeConfig::from_json(c.file.meta("config"));
  c.stats = read_stats(c.file, c.config.dims());
  return c;
}

void save_autoencoder(Context& ctx, const std::string& path, const models::Autoencoder& ae,
                      const data::NormStats& stats) {
  save_model(ctx, path, ae.params(), [&](io::Safetensors& f) {
    f.metadata["format"] = kAeFormat;
    f.metadata["config"] = ae.config().to_json();
    put_stats(f, stats);
  });
}

std::unique_ptr<models::Autoencoder> load_autoencoder(Context& ctx, const AeCheckpoint& c, bool ema) {
  auto ae = std::make_unique<models::Autoencoder>(ctx, c.config, 0);
  load_params(ctx, c.file, ae->params(), ae->params().flat_params(), ema && c.has_ema() ? kEmaPrefix : "");
  return ae;
}

}  // namespace coamd::train
