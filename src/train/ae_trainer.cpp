#include "train/ae_trainer.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <ostream>
#include <random>
#include <sstream>

#include "data/bandai.h"
#include "data/humanml3d.h"
#include "runtime/error.h"
#include "train/optimizer.h"
#include "train/schedule.h"

namespace coamd::train {
namespace {

using nlohmann::json;
constexpr const char* kFormat = "coamd-ae-1";

uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// The dropout masks of step s depend only on (seed, s), so a resumed run redraws them exactly.
uint64_t dropout_seed(uint64_t seed, int64_t step) { return splitmix64(seed ^ splitmix64(uint64_t(step))); }

// Every length-`window` window (stride 1) of every normalised training entry, drawn uniformly.
class WindowSampler {
 public:
  WindowSampler(const data::Dataset& dataset, const data::NormStats& stats, int window)
      : window_(window), dims_(stats.dims()) {
    clips_.reserve(dataset.clips.size());
    for (const data::Motion& m : dataset.clips) {
      std::vector<float> x = m.xyz;
      data::normalize(stats, x.data(), m.frames);
      clips_.push_back(std::move(x));
    }
    for (const data::Entry& e : dataset.entries) {
      if (e.frames < window) continue;
      entries_.push_back(&e);
      total_ += e.frames - window + 1;
      cumulative_.push_back(total_);
    }
  }
  int64_t windows() const { return total_; }

  // out [batch, window, dims]
  void sample(std::mt19937_64& rng, int batch, std::vector<float>& out) const {
    out.resize(size_t(batch) * window_ * dims_);
    std::uniform_int_distribution<int64_t> pick(0, total_ - 1);
    for (int b = 0; b < batch; ++b) {
      const int64_t k = pick(rng);
      const size_t e = std::upper_bound(cumulative_.begin(), cumulative_.end(), k) - cumulative_.begin();
      const int64_t before = e == 0 ? 0 : cumulative_[e - 1];
      const int start = entries_[e]->start + static_cast<int>(k - before);
      const std::vector<float>& clip = clips_[entries_[e]->clip];
      std::copy_n(clip.begin() + int64_t(start) * dims_, size_t(window_) * dims_,
                  out.begin() + int64_t(b) * window_ * dims_);
    }
  }

 private:
  int window_, dims_;
  std::vector<std::vector<float>> clips_;
  std::vector<const data::Entry*> entries_;
  std::vector<int64_t> cumulative_;
  int64_t total_ = 0;
};

void make_parent_dirs(const std::string& path) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  std::error_code error;
  if (!parent.empty()) std::filesystem::create_directories(parent, error);  // open/write reports failures
}

std::vector<float> download_view(Context& ctx, const Tensor& flat, const ParamStore::Entry& e) {
  return download(ctx, flat.view(e.offset, e.shape, e.name));
}

void save_checkpoint(Context& ctx, const std::string& path, const models::Autoencoder& ae,
                     const data::NormStats& stats, const AdamW& opt, const Tensor* ema,
                     const std::mt19937_64& rng, uint64_t seed, const AeTrainOptions& o) {
  io::Safetensors f;
  const ParamStore& store = ae.params();
  for (const auto& e : store.entries()) {
    f.put(e.name, e.shape, download_view(ctx, store.flat_params(), e));
    if (ema) f.put("ema." + e.name, e.shape, download_view(ctx, *ema, e));
  }
  const int64_t flat = static_cast<int64_t>(store.size());
  f.put("optim.m", {flat}, download(ctx, opt.m()));
  f.put("optim.v", {flat}, download(ctx, opt.v()));
  std::ostringstream rng_state;
  rng_state << rng;
  f.metadata["format"] = kFormat;
  f.metadata["config"] = ae.config().to_json();
  f.metadata["normalization"] = stats_to_json(stats);
  f.metadata["train.step"] = std::to_string(opt.steps());
  f.metadata["train.rng"] = rng_state.str();
  f.metadata["train.options"] =
      json{{"seed", seed},         {"batch", o.batch},   {"window", o.window},
           {"lr", o.lr},             {"warmup", o.warmup}, {"milestones", o.milestones},
           {"gamma", o.gamma},       {"max_grad_norm", o.max_grad_norm},
           {"ema_decay", o.ema_decay}, {"data", o.data_dir}, {"split", o.split}}
          .dump();
  make_parent_dirs(path);
  io::write_safetensors(path, f);
}

void load_flat(Context& ctx, const Tensor& flat, const ParamStore& store, const io::Safetensors& f,
               const std::string& prefix) {
  for (const auto& e : store.entries())
    upload(ctx, flat.view(e.offset, e.shape, e.name), f.f32(prefix + e.name, e.shape));
}

// The loss terms of the steps since the last read: each step's three [1] terms are copied on the
// device into one row, and the rows are read back in one transfer at log and checkpoint steps,
// at the end, and every kCapacity steps. A step thus never waits for its forward pass before the
// backward is enqueued; the non-finite check runs on each read, naming the first bad step, and
// happens before any checkpoint is written.
class PendingLosses {
 public:
  static constexpr int kCapacity = 32;
  explicit PendingLosses(Context& ctx)
      : ctx_(ctx), rows_(make_tensor(ctx, {kCapacity, 3}, "ae.pending losses")) {}
  // Queues the copy of step `step`'s terms; true when the rows are full and must be read.
  bool push(const std::array<Tensor, 3>& terms, int64_t step) {
    if (count_ == 0) first_ = step;
    for (int k = 0; k < 3; ++k)
      copy(ctx_, rows_.view(size_t(count_) * 3 + k, {1}, "ae.pending loss"), terms[k]);
    return ++count_ == kCapacity;
  }
  // The pending losses in step order (one blocking read); throws on the first non-finite one.
  std::vector<models::AeLoss> read() {
    if (count_ == 0) return {};
    const std::vector<float> v = download(ctx_, rows_.view(0, {count_, 3}, "ae.pending losses"));
    std::vector<models::AeLoss> out(count_);
    for (int i = 0; i < count_; ++i) {
      out[i] = {v[3 * i], v[3 * i + 1], v[3 * i + 2]};
      if (!std::isfinite(out[i].total()))
        fail(Status::numeric_error, "train ae: the loss is " + std::to_string(out[i].total()) +
                                        " at step " + std::to_string(first_ + i));
    }
    count_ = 0;
    return out;
  }

 private:
  Context& ctx_;
  Tensor rows_;
  int count_ = 0;
  int64_t first_ = 0;
};

std::string format_duration(double seconds) {
  const int s = static_cast<int>(std::max(0.0, seconds) + 0.5);
  char buf[32];
  if (s >= 3600)
    std::snprintf(buf, sizeof buf, "%dh%02dm", s / 3600, s / 60 % 60);
  else
    std::snprintf(buf, sizeof buf, "%dm%02ds", s / 60, s % 60);
  return buf;
}

}  // namespace

std::string stats_to_json(const data::NormStats& stats) {
  return json{{"dims", stats.dims()}, {"frames", stats.frames}, {"std_floor", stats.std_floor},
              {"mean", stats.mean}, {"std", stats.std}}
      .dump();
}

data::NormStats stats_from_json(const std::string& text, const std::string& source) {
  data::NormStats s;
  try {
    const json j = json::parse(text);
    s.mean = j.at("mean").get<std::vector<float>>();
    s.std = j.at("std").get<std::vector<float>>();
    s.frames = j.value("frames", int64_t{0});
    s.std_floor = j.value("std_floor", 0.0f);
  } catch (const json::exception& e) {
    fail(Status::format_error, "'" + source + "': normalization metadata: " + e.what());
  }
  if (s.mean.size() != s.std.size() || s.mean.empty())
    fail(Status::format_error, "'" + source + "': normalization mean and std differ in size");
  return s;
}

bool AeCheckpoint::has_ema() const { return file.has("ema.enc.stem.joint.weight"); }

AeCheckpoint read_ae_checkpoint(const std::string& path) {
  AeCheckpoint c;
  c.file = io::read_safetensors(path);
  if (c.file.meta("format") != kFormat)
    fail(Status::format_error, "'" + path + "' is a '" + c.file.meta("format") +
                                   "' file, not an autoencoder checkpoint (" + kFormat + ")");
  c.config = models::AeConfig::from_json(c.file.meta("config"));
  c.stats = stats_from_json(c.file.meta("normalization"), path);
  if (c.stats.dims() != c.config.dims())
    fail(Status::format_error, "'" + path + "': normalization has " + std::to_string(c.stats.dims()) +
                                   " dims, the model " + std::to_string(c.config.dims()));
  return c;
}

std::unique_ptr<models::Autoencoder> load_autoencoder(Context& ctx, const AeCheckpoint& c, bool ema) {
  auto ae = std::make_unique<models::Autoencoder>(ctx, c.config, 0);
  load_flat(ctx, ae->params().flat_params(), ae->params(), c.file, ema && c.has_ema() ? "ema." : "");
  return ae;
}

data::Dataset load_motion_split(const std::string& dir, const std::string& split, int limit) {
  const std::filesystem::path root(dir);
  if (std::filesystem::exists(root / "index.tsv") && std::filesystem::exists(root / "joints.npy")) {
    data::BandaiOptions options;
    options.split = split;
    data::Dataset d = data::load_bandai(dir, options).data;
    if (limit > 0 && d.entries.size() > static_cast<size_t>(limit)) d.entries.resize(limit);
    return d;
  }
  data::HumanML3DOptions options;
  options.split = split;
  options.limit = limit;
  return data::load_humanml3d(dir, options);
}

AeTrainReport train_autoencoder(Context& ctx, const AeTrainOptions& o, std::ostream* progress) {
  require(!o.out.empty(), "train ae: an output checkpoint path is required");
  require(o.batch > 0 && o.steps >= 0 && o.window > 0 && o.window % 4 == 0,
          "train ae: batch and steps must be positive and the window a multiple of 4");
  require(o.ema_decay >= 0 && o.ema_decay < 1, "train ae: the EMA decay must be in [0, 1)");

  const data::Dataset dataset = load_motion_split(o.data_dir, o.split, o.limit);
  require(!dataset.entries.empty(), "train ae: no clips in split '" + o.split + "' of '" + o.data_dir + "'");

  std::unique_ptr<AeCheckpoint> resumed;
  if (!o.resume.empty()) resumed = std::make_unique<AeCheckpoint>(read_ae_checkpoint(o.resume));
  models::AeConfig config;
  data::NormStats stats;
  if (resumed) {
    config = resumed->config;
    stats = resumed->stats;
  } else {
    config = models::AeConfig::preset(o.preset);
    if (o.dropout >= 0) config.dropout = o.dropout;
    if (!o.loss.empty()) config.loss = o.loss;
    config.loss_kind();  // rejects an unknown name before any work
    std::vector<const data::Motion*> clips;
    for (const auto& m : dataset.clips) clips.push_back(&m);
    stats = data::compute_stats(clips);
  }
  require(dataset.skeleton && dataset.skeleton->num_joints() == config.joints,
          "train ae: the dataset's skeleton does not match the model's " + std::to_string(config.joints) + " joints");

  const WindowSampler sampler(dataset, stats, o.window);
  require(sampler.windows() > 0, "train ae: no clip of split '" + o.split + "' has " +
                                     std::to_string(o.window) + " frames");
  models::Autoencoder ae(ctx, config, o.seed);
  AdamWConfig adam;
  adam.beta1 = 0.9f;
  adam.beta2 = 0.99f;
  adam.weight_decay = 0.0f;
  adam.max_grad_norm = o.max_grad_norm;
  AdamW opt(ctx, ae.params(), adam);
  LrSchedule schedule;
  schedule.base_lr = o.lr;
  schedule.warmup_steps = o.warmup;
  schedule.kind = LrSchedule::multistep;
  schedule.milestones = o.milestones;
  schedule.gamma = o.gamma;

  Tensor ema;
  if (o.ema_decay > 0) {
    ema = make_tensor(ctx, {static_cast<int64_t>(ae.params().size())}, "ae.ema");
    copy(ctx, ema, ae.params().flat_params());
  }
  std::mt19937_64 rng(o.seed);
  int64_t step = 0;
  uint64_t seed = o.seed;
  if (resumed) {
    const io::Safetensors& f = resumed->file;
    // The run's own seed keeps drawing its dropout masks, whatever --seed the resume was given.
    try {
      seed = json::parse(f.meta("train.options")).at("seed").get<uint64_t>();
    } catch (const json::exception& e) {
      fail(Status::format_error, "'" + o.resume + "': train.options: " + e.what());
    }
    load_flat(ctx, ae.params().flat_params(), ae.params(), f, "");
    const int64_t flat = static_cast<int64_t>(ae.params().size());
    upload(ctx, opt.m(), f.f32("optim.m", {flat}));
    upload(ctx, opt.v(), f.f32("optim.v", {flat}));
    step = std::stoll(f.meta("train.step"));
    opt.set_state(step);
    std::istringstream state(f.meta("train.rng"));
    state >> rng;
    if (!state) fail(Status::format_error, "'" + o.resume + "': unreadable train.rng state");
    if (!ema.empty()) {
      if (resumed->has_ema())
        load_flat(ctx, ema, ae.params(), f, "ema.");
      else
        copy(ctx, ema, ae.params().flat_params());
    }
  }

  std::ofstream csv;
  if (!o.log_csv.empty()) {
    const bool fresh = o.resume.empty() || !std::filesystem::exists(o.log_csv) ||
                       std::filesystem::file_size(o.log_csv) == 0;
    make_parent_dirs(o.log_csv);
    csv.open(o.log_csv, fresh ? std::ios::out | std::ios::trunc : std::ios::app);
    if (!csv) fail(Status::io_error, "cannot open log file '" + o.log_csv + "'");
    if (fresh) csv << "step,loss,joint,bone,motion,lr,elapsed_s\n";
  }

  AeTrainReport report;
  report.first_step = step;
  report.windows = sampler.windows();
  report.clips = static_cast<int>(dataset.clips.size());
  const Tensor x = make_tensor(ctx, {o.batch, o.window, config.dims()}, "ae.batch");
  const std::vector<int> lengths(o.batch, o.window);
  std::vector<float> host;
  StagedUpload<float> upload_batch;  // the step's batch goes to the device without a queue drain
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  auto checkpoint = [&] { save_checkpoint(ctx, o.out, ae, stats, opt, ema.empty() ? nullptr : &ema, rng, seed, o); };

  PendingLosses pending(ctx);
  models::AeLoss loss;  // of the last step read
  while (step < o.steps) {
    sampler.sample(rng, o.batch, host);
    upload_batch(ctx, x, host);
    ae.params().zero_grads(ctx);
    ae.forward_enqueue(x, lengths, true, dropout_seed(seed, step));
    const bool full = pending.push(ae.loss_terms(), step);
    ae.backward();
    const float lr = schedule.at(step);
    opt.step(ctx, lr);
    if (!ema.empty()) ema_update(ctx, ema, ae.params().flat_params(), o.ema_decay);
    ++step;

    const bool last = step == o.steps;
    const bool log = o.log_every > 0 && (step % o.log_every == 0 || last);
    const bool save = o.checkpoint_every > 0 && step % o.checkpoint_every == 0 && !last;
    if (full || log || save || last)
      for (const models::AeLoss& l : pending.read()) {
        report.losses.push_back(l.total());
        loss = l;
      }
    if (log) {
      const double secs = elapsed();
      const double rate = double(step - report.first_step) / std::max(secs, 1e-9);
      if (csv.is_open()) {
        csv << step << ',' << std::setprecision(9) << loss.total() << ',' << loss.joint << ','
            << loss.bone << ',' << loss.motion << ',' << lr << ',' << std::setprecision(6) << secs << '\n';
        csv.flush();
      }
      if (progress) {
        char line[256];
        std::snprintf(line, sizeof line,
                      "step %lld/%d  loss %.5f (joint %.5f bone %.5f motion %.5f)  lr %.2e  %.2f steps/s  ETA %s",
                      static_cast<long long>(step), o.steps, loss.total(), loss.joint, loss.bone,
                      loss.motion, lr, rate, format_duration((o.steps - step) / std::max(rate, 1e-9)).c_str());
        *progress << line << std::endl;
      }
    }
    if (save) checkpoint();
  }
  ctx.finish();
  report.seconds = elapsed();
  report.steps = step;
  report.steps_per_second = double(step - report.first_step) / std::max(report.seconds, 1e-9);
  checkpoint();
  return report;
}

}  // namespace coamd::train
