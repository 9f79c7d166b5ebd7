#include "train/loop.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <ostream>

#include "runtime/error.h"
#include "runtime/splitmix.h"
#include "train/checkpoint.h"

namespace coamd::train {
namespace {

// values = the mean of every replica's values.
void mean_over(Replicas& replicas, std::vector<float>& values, const std::string& what) {
  replicas.sum(values, what);
  const float scale = 1.0f / static_cast<float>(replicas.count());
  for (float& v : values) v *= scale;
}

// Fails unless every replica starts the same run: the same step count, start step and initial
// parameters (a rank given another seed, preset or checkpoint would train apart, or wait forever
// on sums of other lengths). Each fact is summed in 8-bit pieces (exact in fp32 up to 65793
// replicas): the replica whose fact is the largest sees a sum below count x its own.
void check_same_run(Context& ctx, Replicas& replicas, const std::vector<const ParamStore*>& stores, int64_t steps,
                    int64_t first_step, const std::string& name) {
  uint64_t values = 0, digest = 0;
  for (const ParamStore* store : stores) {
    const std::vector<float> p = download(ctx, store->flat_params());
    digest = splitmix64(digest ^ fnv1a(std::string(reinterpret_cast<const char*>(p.data()), p.size() * sizeof(float))));
    values += p.size();
  }
  const uint64_t facts[] = {uint64_t(steps), uint64_t(first_step), values, digest};
  std::vector<float> pieces;
  for (const uint64_t fact : facts)
    for (int k = 0; k < 8; ++k) pieces.push_back(static_cast<float>((fact >> (8 * k)) & 0xff));
  std::vector<float> sums = pieces;
  replicas.sum(sums, name + ": the replicas' runs");
  for (size_t i = 0; i < pieces.size(); ++i)
    if (sums[i] != pieces[i] * static_cast<float>(replicas.count()))
      fail(Status::invalid_argument, name + ": replica " + std::to_string(replicas.rank()) +
                                         " starts another run than the others (step count, start step or initial "
                                         "parameters differ): every rank needs the same options, seed and checkpoint");
}

// The device randomness of a replica's shard: replica 0 keeps the step seed (one replica is a
// plain run), the others derive their own so that shards draw independent masks.
uint64_t replica_seed(uint64_t step_seed, int rank) {
  return rank == 0 ? step_seed : splitmix64(step_seed ^ uint64_t(rank));
}

// The losses of the steps since the last read: each step's [1] total (when the network gives one)
// and terms are copied on the device into one row, and the rows are read back in one transfer at
// log and checkpoint steps, at the end, and every kCapacity steps. A step thus never waits for its
// forward pass before the backward is enqueued; the non-finite check runs on each read, naming the
// first bad step, and happens before any checkpoint is written. Data-parallel, the rows are the
// replicas' mean, so every replica logs and checks the same losses.
class PendingLosses {
 public:
  static constexpr int kCapacity = 32;
  struct Row {
    float total = 0;
    std::vector<float> terms;
  };
  PendingLosses(Context& ctx, const std::string& name, int terms, Replicas* replicas)
      : ctx_(ctx), name_(name), width_(terms + 1), replicas_(replicas),
        rows_(make_tensor(ctx, {kCapacity, terms + 1}, name + ".pending losses")) {}
  // Queues the copy of step `step`'s losses; true when the rows are full and must be read.
  bool push(const Losses& losses, int64_t step) {
    require(static_cast<int>(losses.terms.size()) == width_ - 1,
            name_ + ": forward returned " + std::to_string(losses.terms.size()) + " loss terms, not " +
                std::to_string(width_ - 1));
    if (count_ == 0) first_ = step;
    summed_ = losses.total.empty();
    const size_t row = size_t(count_) * width_;
    if (!summed_) copy(ctx_, rows_.view(row, {1}, name_ + ".pending loss"), losses.total);
    for (int k = 1; k < width_; ++k)
      copy(ctx_, rows_.view(row + k, {1}, name_ + ".pending loss term"), losses.terms[k - 1]);
    return ++count_ == kCapacity;
  }
  // The pending rows in step order (one blocking read); throws on the first non-finite loss.
  std::vector<Row> read() {
    if (count_ == 0) return {};
    std::vector<float> v = download(ctx_, rows_.view(0, {count_, width_}, name_ + ".pending losses"));
    if (replicas_) mean_over(*replicas_, v, name_ + ": the losses of steps from " + std::to_string(first_));
    std::vector<Row> out(count_);
    for (int i = 0; i < count_; ++i) {
      Row& r = out[i];
      r.terms.assign(v.begin() + int64_t(i) * width_ + 1, v.begin() + int64_t(i + 1) * width_);
      r.total = v[size_t(i) * width_];
      if (summed_) {
        r.total = 0.0f;
        for (float t : r.terms) r.total += t;
      }
      if (!std::isfinite(r.total))
        fail(Status::numeric_error,
             name_ + ": the loss is " + std::to_string(r.total) + " at step " + std::to_string(first_ + i));
    }
    count_ = 0;
    return out;
  }

 private:
  Context& ctx_;
  std::string name_;
  int width_;  // the total, then the terms
  Replicas* replicas_;  // null: this process alone
  Tensor rows_;
  bool summed_ = true;  // the network gives no total: it is the sum of the terms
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

nlohmann::json schedule_json(const LrSchedule& s) {
  static const char* const kinds[] = {"constant", "multistep", "cosine"};
  nlohmann::json j = {{"lr", s.base_lr}, {"warmup", s.warmup_steps}, {"schedule", kinds[s.kind]}};
  if (s.kind == LrSchedule::multistep) {
    j["milestones"] = s.milestones;
    j["gamma"] = s.gamma;
  }
  if (s.kind == LrSchedule::cosine) {
    j["total_steps"] = s.total_steps;
    j["min_lr"] = s.min_lr;
  }
  return j;
}

void check_trainable(const Trainable& n) {
  require(n.params && n.params->allocated(), n.name + ": the network has no allocated parameters");
  require(n.batch && n.forward && n.backward && n.describe,
          n.name + ": the network must supply batch, forward, backward and describe");
  require(!n.loss_terms.empty(), n.name + ": the network names no loss terms");
  for (const Trainable::Part& part : n.parts)
    require(part.params && part.params->allocated() && !part.prefix.empty(),
            n.name + ": every further part needs a prefix and allocated parameters");
  require(n.eval_terms.empty() == !n.evaluate, n.name + ": an evaluation needs names for its values, and the reverse");
  require(n.options.is_object(), n.name + ": the network's options must be a JSON object");
  io::Safetensors described;
  n.describe(described);
  require(described.metadata.count("format") != 0, n.name + ": the network's checkpoint has no format");
}

// The CSV log: a header on a fresh file, appended rows when resuming one.
std::ofstream open_log(const LoopOptions& o, const Trainable& n) {
  std::ofstream csv;
  if (o.log_csv.empty()) return csv;
  const bool fresh = !o.resume || !std::filesystem::exists(o.log_csv) || std::filesystem::file_size(o.log_csv) == 0;
  const std::filesystem::path parent = std::filesystem::path(o.log_csv).parent_path();
  std::error_code ignored;  // opening reports a directory that could not be made
  if (!parent.empty()) std::filesystem::create_directories(parent, ignored);
  csv.open(o.log_csv, fresh ? std::ios::out | std::ios::trunc : std::ios::app);
  if (!csv) fail(Status::io_error, "cannot open log file '" + o.log_csv + "'");
  if (fresh) {
    csv << "step,loss";
    for (const std::string& term : n.loss_terms) csv << ',' << term;
    for (const std::string& term : n.eval_terms) csv << ',' << term;
    csv << ",lr,elapsed_s\n";
  }
  return csv;
}

}  // namespace

void check_loop_options(const LoopOptions& o, const std::string& name) {
  require(!o.out.empty(), name + ": an output checkpoint path is required");
  require(o.steps >= 0, name + ": the step count must not be negative");
  require(o.ema_decay >= 0 && o.ema_decay < 1, name + ": the EMA decay must be in [0, 1)");
  require(o.checkpoint_every >= 0 && o.log_every >= 0 && o.eval_every >= 0,
          name + ": checkpoint, log and evaluation intervals must not be negative");
}

LoopOptions loop_options(const TrainOptions& o, const std::string& name) {
  LoopOptions loop;
  loop.steps = o.steps;
  LrSchedule& s = loop.schedule;
  s.base_lr = o.lr;
  s.warmup_steps = o.warmup;
  s.milestones = o.milestones;
  s.gamma = o.gamma;
  s.total_steps = o.steps;
  if (o.schedule == "constant")
    s.kind = LrSchedule::constant;
  else if (o.schedule == "multistep")
    s.kind = LrSchedule::multistep;
  else if (o.schedule == "cosine")
    s.kind = LrSchedule::cosine;
  else
    fail(Status::invalid_argument, name + ": unknown schedule '" + o.schedule + "' (constant, multistep or cosine)");
  loop.adam.max_grad_norm = o.max_grad_norm;
  loop.ema_decay = o.ema_decay;
  loop.seed = o.seed;
  loop.out = o.out;
  loop.checkpoint_every = o.checkpoint_every;
  loop.log_csv = o.log_csv;
  loop.log_every = o.log_every;
  loop.eval_every = o.eval_every;
  loop.replicas = o.replicas;
  check_loop_options(loop, name);
  return loop;
}

uint64_t step_seed(uint64_t seed, int64_t step) { return splitmix64(seed ^ splitmix64(uint64_t(step))); }

LoopReport run_training(Context& ctx, Trainable& n, const LoopOptions& o, std::ostream* progress) {
  check_loop_options(o, n.name);
  check_trainable(n);
  Replicas* const replicas = o.replicas && o.replicas->count() > 1 ? o.replicas : nullptr;
  const int rank = replicas ? replicas->rank() : 0;
  require(!replicas || n.sharded, n.name + ": this network does not train data-parallel (" +
                                      std::to_string(replicas ? replicas->count() : 1) + " replicas)");
  const bool root = rank == 0;  // logs, evaluates and writes checkpoints
  if (!root) progress = nullptr;
  // The network's parameters, then its further parts: each optimised and kept on its own.
  struct Trained {
    std::string prefix;
    ParamStore& params;
    AdamW opt;
    Tensor ema;
  };
  std::vector<Trained> stores;
  stores.reserve(1 + n.parts.size());
  stores.push_back({"", *n.params, AdamW(ctx, *n.params, o.adam), Tensor{}});
  for (const Trainable::Part& part : n.parts)
    stores.push_back({part.prefix, *part.params, AdamW(ctx, *part.params, o.adam), Tensor{}});
  for (Trained& t : stores)
    if (o.ema_decay > 0) {
      t.ema = make_tensor(ctx, {static_cast<int64_t>(t.params.size())}, n.name + "." + t.prefix + "ema");
      copy(ctx, t.ema, t.params.flat_params());
    }
  std::mt19937_64 rng(o.seed);
  uint64_t seed = o.seed;
  int64_t step = 0;
  if (o.resume) {
    const io::Safetensors& f = *o.resume;
    seed = checkpoint_seed(f);  // the run's own seed keeps drawing, whatever seed the resume was given
    for (Trained& t : stores) {
      load_params(ctx, f, t.params, t.params.flat_params(), t.prefix);
      load_optimizer(ctx, f, t.opt, t.prefix);
      if (t.ema.empty()) continue;
      if (has_ema(f))
        load_params(ctx, f, t.params, t.ema, kEmaPrefix + t.prefix);
      else
        copy(ctx, t.ema, t.params.flat_params());
    }
    step = stores.front().opt.steps();
    rng = read_rng(f);
  }
  if (replicas) {
    std::vector<const ParamStore*> params;
    for (const Trained& t : stores) params.push_back(&t.params);
    check_same_run(ctx, *replicas, params, o.steps, step, n.name);
  }
  std::ofstream csv;
  if (root) csv = open_log(o, n);

  nlohmann::json run_options = n.options;
  run_options.update(schedule_json(o.schedule));
  run_options.update({{"seed", seed},
                      {"beta1", o.adam.beta1},
                      {"beta2", o.adam.beta2},
                      {"weight_decay", o.adam.weight_decay},
                      {"max_grad_norm", o.adam.max_grad_norm},
                      {"ema_decay", o.ema_decay}});
  auto checkpoint = [&] {
    io::Safetensors f;
    n.describe(f);
    for (const Trained& t : stores) {
      put_params(ctx, f, t.params, t.params.flat_params(), t.prefix);
      if (!t.ema.empty()) put_params(ctx, f, t.params, t.ema, kEmaPrefix + t.prefix);
      put_optimizer(ctx, f, t.opt, t.prefix);
    }
    put_rng(f, rng);
    f.metadata["train.options"] = run_options.dump();
    write_checkpoint(o.out, f);
  };

  LoopReport report;
  report.first_step = step;
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  PendingLosses pending(ctx, n.name, static_cast<int>(n.loss_terms.size()), replicas);
  // Data-parallel: every store's gradients in one host buffer, one sum over the replicas, written
  // back as the replicas' mean.
  std::vector<float> grads;
  auto sum_gradients = [&](int64_t step) {
    ctx.finish();  // the step's compute, apart from the sum's time
    const auto start = std::chrono::steady_clock::now();
    auto transfer = [&](bool to_host) {  // the stores' gradients end to end in `grads`
      size_t at = 0;
      for (const Trained& t : stores) {
        const Tensor g = t.params.flat_grads();
        cl::CommandQueue& q = ctx.queue();
        const size_t offset = g.offset * 4;
        check_cl(to_host ? q.enqueueReadBuffer(g.buffer, CL_TRUE, offset, g.bytes(), grads.data() + at)
                         : q.enqueueWriteBuffer(g.buffer, CL_TRUE, offset, g.bytes(), grads.data() + at),
                 to_host ? "clEnqueueReadBuffer" : "clEnqueueWriteBuffer", n.name + ": gradients '" + g.name + "'");
        if (!to_host) mark_written(g);
        at += size_t(g.numel());
      }
    };
    size_t total = 0;
    for (const Trained& t : stores) total += t.params.size();
    grads.resize(total);
    transfer(true);
    mean_over(*replicas, grads, n.name + ": the gradients of step " + std::to_string(step));
    transfer(false);
    if (step > report.first_step)  // the first sum also waits out the replicas' unequal start-up
      report.sum_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  PendingLosses::Row loss;  // of the last step read
  loss.terms.assign(n.loss_terms.size(), 0.0f);
  while (step < o.steps) {
    n.batch(rng, step);
    for (Trained& t : stores) t.params.zero_grads(ctx);
    const bool full = pending.push(n.forward(replica_seed(step_seed(seed, step), n.draws_whole_batch ? 0 : rank)), step);
    n.backward();
    if (replicas) sum_gradients(step);
    const float lr = o.schedule.at(step);
    for (Trained& t : stores) {
      t.opt.step(ctx, lr);
      if (!t.ema.empty()) ema_update(ctx, t.ema, t.params.flat_params(), o.ema_decay);
    }
    ++step;

    const bool last = step == o.steps;
    const bool evaluate = n.evaluate && o.eval_every > 0 && (step % o.eval_every == 0 || last);
    const bool log = (o.log_every > 0 && (step % o.log_every == 0 || last)) || evaluate;
    const bool save = o.checkpoint_every > 0 && step % o.checkpoint_every == 0 && !last;
    // Every replica reads at the same steps (the read sums over them); only replica 0 acts on them.
    if (full || log || save || last)
      for (PendingLosses::Row& row : pending.read()) {
        report.losses.push_back(row.total);
        loss = std::move(row);
      }
    if (evaluate && root) {
      std::vector<float> values = n.evaluate();
      require(values.size() == n.eval_terms.size(), n.name + ": the evaluation returned " +
                                                        std::to_string(values.size()) + " values, not " +
                                                        std::to_string(n.eval_terms.size()));
      report.eval_steps.push_back(step);
      report.evals.push_back(std::move(values));
    }
    if (log && root) {
      const double secs = elapsed();
      const double rate = double(step - report.first_step) / std::max(secs, 1e-9);
      if (csv.is_open()) {
        csv << step << ',' << std::setprecision(9) << loss.total;
        for (float term : loss.terms) csv << ',' << term;
        for (size_t k = 0; k < n.eval_terms.size(); ++k) {  // blank on steps without an evaluation
          csv << ',';
          if (evaluate) csv << report.evals.back()[k];
        }
        csv << ',' << lr << ',' << std::setprecision(6) << secs << '\n';
        csv.flush();
      }
      if (progress) {
        std::string terms;
        char part[96];
        for (size_t k = 0; k < loss.terms.size(); ++k) {
          std::snprintf(part, sizeof part, "%s%s %.5f", k ? " " : "", n.loss_terms[k].c_str(), loss.terms[k]);
          terms += part;
        }
        for (size_t k = 0; evaluate && k < n.eval_terms.size(); ++k) {
          std::snprintf(part, sizeof part, "  %s %.5f", n.eval_terms[k].c_str(), report.evals.back()[k]);
          terms += part;
        }
        char line[768];
        std::snprintf(line, sizeof line, "step %lld/%lld  loss %.5f (%s)  lr %.2e  %.2f steps/s  ETA %s",
                      static_cast<long long>(step), static_cast<long long>(o.steps), loss.total, terms.c_str(), lr,
                      rate, format_duration((o.steps - step) / std::max(rate, 1e-9)).c_str());
        *progress << line << std::endl;
      }
    }
    if (save && root) checkpoint();
  }
  ctx.finish();
  report.seconds = elapsed();
  report.steps = step;
  report.steps_per_second = double(step - report.first_step) / std::max(report.seconds, 1e-9);
  report.replicas = replicas ? replicas->count() : 1;
  if (root) checkpoint();
  return report;
}

}  // namespace coamd::train
