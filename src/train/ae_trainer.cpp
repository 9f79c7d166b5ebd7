#include "train/ae_trainer.h"

#include <memory>

#include "data/motion_split.h"
#include "data/windows.h"
#include "runtime/error.h"
#include "train/checkpoint.h"

namespace coamd::train {

AeTrainReport train_autoencoder(Context& ctx, const AeTrainOptions& o, std::ostream* progress) {
  const std::string name = "train ae";
  LoopOptions loop = loop_options(o, name);
  loop.adam.weight_decay = 0.0f;
  require(o.batch > 0 && o.window > 0 && o.window % 4 == 0,
          name + ": batch must be positive and the window a multiple of 4");

  const data::Dataset dataset = data::load_motion_split(o.data_dir, o.split, o.limit, o.held_out_styles);
  require(!dataset.entries.empty(), name + ": no clips in split '" + o.split + "' of '" + o.data_dir + "'");

  std::unique_ptr<AeCheckpoint> resumed;
  if (!o.resume.empty()) {
    resumed = std::make_unique<AeCheckpoint>(read_ae_checkpoint(o.resume));
    loop.resume = &resumed->file;
  }
  models::AeConfig config;
  data::NormStats stats;
  if (resumed) {
    config = resumed->config;
    stats = resumed->stats;
  } else {
    config = models::AeConfig::preset(o.preset);
    require(o.width >= 0 && o.latent >= 0, name + ": --width and --latent must be positive (0: the preset's)");
    if (o.width > 0) config.width = o.width;
    if (o.latent > 0) config.latent = o.latent;
    if (o.dropout >= 0) config.dropout = o.dropout;
    if (!o.loss.empty()) config.loss = o.loss;
    config.loss_kind();  // rejects an unknown name before any work
    stats = data::dataset_stats(dataset);
  }
  require(dataset.skeleton && dataset.skeleton->num_joints() == config.joints,
          name + ": the dataset's skeleton does not match the model's " + std::to_string(config.joints) + " joints");

  const data::WindowSampler sampler(dataset, stats, o.window);
  require(sampler.windows() > 0, name + ": no clip of split '" + o.split + "' has " +
                                     std::to_string(o.window) + " frames");
  models::Autoencoder ae(ctx, config, o.seed);

  // This replica's windows of each global batch (all of them when training alone).
  const Shard shard = batch_shard(o.replicas, o.batch, name);
  const size_t window_values = size_t(o.window) * config.dims();
  const Tensor x = make_tensor(ctx, {shard.size, o.window, config.dims()}, "ae.batch");
  const std::vector<int> lengths(shard.size, o.window);
  std::vector<float> host, host_shard;
  StagedUpload<float> upload_batch;  // the step's batch goes to the device without a queue drain
  Trainable network;
  network.name = name;
  network.params = &ae.params();
  network.loss_terms = {"joint", "bone", "motion"};
  network.batch = [&](std::mt19937_64& rng, int64_t) {
    sampler.sample(rng, o.batch, host);
    shard.take(host, window_values, host_shard);
    upload_batch(ctx, x, host_shard);
  };
  network.forward = [&](uint64_t seed) {
    ae.forward_enqueue(x, lengths, true, seed);
    const std::array<Tensor, 3> terms = ae.loss_terms();
    return Losses{{terms.begin(), terms.end()}, Tensor{}};  // the loss is their sum
  };
  network.backward = [&] { ae.backward(); };
  network.describe = [&](io::Safetensors& f) {
    f.metadata["format"] = kAeFormat;
    f.metadata["config"] = ae.config().to_json();
    put_stats(f, stats);
  };
  network.sharded = true;
  network.options = {{"batch", o.batch}, {"window", o.window}, {"data", o.data_dir}, {"split", o.split}};

  AeTrainReport report;
  static_cast<LoopReport&>(report) = run_training(ctx, network, loop, progress);
  report.windows = sampler.windows();
  report.clips = static_cast<int>(dataset.clips.size());
  return report;
}

}  // namespace coamd::train
