#include "train/checkpoint.h"

#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "io/json_fields.h"
#include "runtime/error.h"

namespace coamd::train {
namespace {

std::string quoted(const io::Safetensors& file) { return "'" + file.source() + "'"; }

int64_t flat_size(const AdamW& optimizer) { return optimizer.m().numel(); }

}  // namespace

io::Safetensors read_checkpoint(const std::string& path, const std::string& format, const std::string& kind) {
  return check_checkpoint(io::read_safetensors(path), format, kind);
}

io::Safetensors check_checkpoint(io::Safetensors file, const std::string& format, const std::string& kind) {
  const auto found = file.metadata.find("format");
  const std::string actual = found == file.metadata.end() ? "" : found->second;
  if (actual != format)
    fail(Status::format_error, quoted(file) + " is a '" + actual + "' file, not " + kind + " (" + format + ")");
  return file;
}

io::Safetensors inference_weights(const io::Safetensors& file) {
  io::Safetensors out(file.source());
  out.metadata = file.metadata;
  out.metadata.erase("train.rng");
  const std::string ema = kEmaPrefix;
  for (const auto& [name, t] : file.tensors()) {
    if (name.find("optim.") != std::string::npos) continue;
    const bool is_ema = name.compare(0, ema.size(), ema) == 0;
    if (!is_ema && file.has(ema + name)) continue;  // its EMA takes its place
    const std::string kept = is_ema ? name.substr(ema.size()) : name;
    if (t.dtype == DType::f32)
      out.put(kept, t.shape, t.f32);
    else
      out.put_i32(kept, t.shape, t.i32);
  }
  return out;
}

void write_checkpoint(const std::string& path, const io::Safetensors& file) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  std::error_code ignored;  // the write itself reports a directory that could not be made
  if (!parent.empty()) std::filesystem::create_directories(parent, ignored);
  io::write_safetensors(path, file);
}

void save_model(Context& ctx, const std::string& path, const ParamStore& store,
                const std::function<void(io::Safetensors&)>& describe) {
  io::Safetensors f;
  describe(f);
  put_params(ctx, f, store, store.flat_params());
  write_checkpoint(path, f);
}

void put_params(Context& ctx, io::Safetensors& file, const ParamStore& store, const Tensor& flat,
                const std::string& prefix) {
  for (const auto& e : store.entries())
    file.put(prefix + e.name, e.shape, download(ctx, flat.view(e.offset, e.shape, e.name)));
}

void load_params(Context& ctx, const io::Safetensors& file, const ParamStore& store, const Tensor& flat,
                 const std::string& prefix) {
  for (const auto& e : store.entries())
    upload(ctx, flat.view(e.offset, e.shape, e.name), file.f32(prefix + e.name, e.shape));
}

bool has_ema(const io::Safetensors& file) {
  const auto next = file.tensors().lower_bound(kEmaPrefix);
  return next != file.tensors().end() && next->first.rfind(kEmaPrefix, 0) == 0;
}

void put_optimizer(Context& ctx, io::Safetensors& file, const AdamW& optimizer, const std::string& prefix) {
  file.put(prefix + "optim.m", {flat_size(optimizer)}, download(ctx, optimizer.m()));
  file.put(prefix + "optim.v", {flat_size(optimizer)}, download(ctx, optimizer.v()));
  file.metadata["train.step"] = std::to_string(optimizer.steps());
}

void load_optimizer(Context& ctx, const io::Safetensors& file, AdamW& optimizer, const std::string& prefix) {
  upload(ctx, optimizer.m(), file.f32(prefix + "optim.m", {flat_size(optimizer)}));
  upload(ctx, optimizer.v(), file.f32(prefix + "optim.v", {flat_size(optimizer)}));
  optimizer.set_state(checkpoint_step(file));
}

int64_t checkpoint_step(const io::Safetensors& file) {
  const std::string& text = file.meta("train.step");
  size_t used = 0;
  int64_t step = -1;
  try {
    step = std::stoll(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty() || step < 0)
    fail(Status::format_error, quoted(file) + ": train.step '" + text + "' is not a step count");
  return step;
}

void put_rng(io::Safetensors& file, const std::mt19937_64& rng) {
  std::ostringstream state;
  state << rng;
  file.metadata["train.rng"] = state.str();
}

std::mt19937_64 read_rng(const io::Safetensors& file) {
  std::mt19937_64 rng;
  std::istringstream state(file.meta("train.rng"));
  state >> rng;
  if (!state) fail(Status::format_error, quoted(file) + ": unreadable train.rng state");
  return rng;
}

uint64_t checkpoint_seed(const io::Safetensors& file) {
  try {
    return io::json_field<uint64_t>(nlohmann::json::parse(file.meta("train.options")), "seed",
                                    quoted(file) + ": train.options");
  } catch (const nlohmann::json::exception& e) {
    fail(Status::format_error, quoted(file) + ": train.options: " + e.what());
  }
}

void put_stats(io::Safetensors& file, const data::NormStats& stats) {
  file.metadata["normalization"] = data::stats_to_json(stats);
}

data::NormStats read_stats(const io::Safetensors& file, int dims) {
  data::NormStats stats = data::stats_from_json(file.meta("normalization"), quoted(file) + ": normalization metadata");
  if (stats.dims() != dims)
    fail(Status::format_error, quoted(file) + ": normalization has " + std::to_string(stats.dims()) +
                                   " dims, the model " + std::to_string(dims));
  return stats;
}

}  // namespace coamd::train
