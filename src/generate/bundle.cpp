#include "generate/bundle.h"

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "io/atomic_file.h"
#include "io/json_fields.h"
#include "io/safetensors.h"
#include "runtime/error.h"
#include "train/checkpoint.h"
#include "train/gen_inputs.h"

#ifdef COAMD_DEFAULT_MODEL
// The bytes of model/*.safetensors, placed by cmake/default_model.S.in.
extern "C" const char coamd_default_ae[], coamd_default_ae_end[];
extern "C" const char coamd_default_recognizer[], coamd_default_recognizer_end[];
extern "C" const char coamd_default_generator[], coamd_default_generator_end[];
#endif

namespace coamd::generate {
namespace {

constexpr const char* kPartNames[] = {"ae", "recognizer", "generator"};

// The bytes of the default bundle's file `name` as the library holds it.
std::string default_part_bytes(const std::string& name) {
#ifdef COAMD_DEFAULT_MODEL
  const char* begin = nullptr;
  const char* end = nullptr;
  if (name == "ae") begin = coamd_default_ae, end = coamd_default_ae_end;
  if (name == "recognizer") begin = coamd_default_recognizer, end = coamd_default_recognizer_end;
  if (name == "generator") begin = coamd_default_generator, end = coamd_default_generator_end;
  if (begin != nullptr) return std::string(begin, end);
#endif
  fail(Status::io_error, "this build of coamd has no default model (model/" + name +
                             ".safetensors was missing when it was built): give the " + name +
                             " checkpoint, or --model DIR with a bundle (coamd bundle)");
}

io::Safetensors default_part(const std::string& name) {
  return io::Safetensors::parse(default_part_bytes(name), "<default model>/" + name + ".safetensors");
}

}  // namespace

std::string bundle_file_bytes(const std::string& path, const std::string& part) {
  return path.empty() ? default_part_bytes(part) : io::read_file(path);
}

bool has_default_bundle() {
#ifdef COAMD_DEFAULT_MODEL
  return true;
#else
  return false;
#endif
}

BundleFiles bundle_in(const std::string& directory) {
  BundleFiles files;
  std::string* slots[] = {&files.ae, &files.recognizer, &files.generator};
  for (int i = 0; i < 3; ++i) {
    const std::filesystem::path p = std::filesystem::path(directory) / (std::string(kPartNames[i]) + ".safetensors");
    std::error_code ec;
    if (!std::filesystem::is_regular_file(p, ec))
      fail(Status::io_error, "model bundle '" + directory + "' has no " + p.filename().string() +
                                 " (a bundle holds ae, recognizer and generator .safetensors; coamd bundle makes one)");
    *slots[i] = p.string();
  }
  return files;
}

train::AeCheckpoint read_bundle_ae(const std::string& path) {
  return path.empty() ? train::ae_checkpoint(default_part("ae")) : train::read_ae_checkpoint(path);
}

train::MarCheckpoint read_bundle_recognizer(const std::string& path) {
  return path.empty() ? train::mar_checkpoint(default_part("recognizer")) : train::read_mar_checkpoint(path);
}

train::GenCheckpoint read_bundle_generator(const std::string& path) {
  return path.empty() ? train::gen_checkpoint(default_part("generator")) : train::read_gen_checkpoint(path);
}

Models LoadedModels::models() const {
  return {*ae, ae_checkpoint.stats, *mar, mar_checkpoint.stats, *generator, cfg_scale};
}

namespace {

constexpr const char* kSamplingKey = "sampling";

// The generator file's sampling.cfg_scale: Status::format_error naming the file when malformed.
float bundled_cfg_scale(const train::GenCheckpoint& gen) {
  const auto it = gen.file.metadata.find(kSamplingKey);
  if (it == gen.file.metadata.end()) return kPaperCfgScale;
  const nlohmann::json j = nlohmann::json::parse(it->second, nullptr, false);
  return io::json_field<float>(j, "cfg_scale", "'" + gen.file.source() + "': metadata '" + kSamplingKey + "'");
}

// Status::format_error when the generator was not trained on latents and texts of these widths.
void check_fit(const train::AeCheckpoint& ae, const train::MarCheckpoint& mar, const train::GenCheckpoint& gen) {
  const auto& t = gen.config.transformer;
  if (ae.config.latent != t.channels)
    fail(Status::format_error, "'" + gen.file.source() + "' generates " + std::to_string(t.channels) +
                                   "-channel latents, but the autoencoder '" + ae.file.source() + "' has " +
                                   std::to_string(ae.config.latent) + ": use the autoencoder it was trained on");
  if (mar.config.embed != t.condition)
    fail(Status::format_error, "'" + gen.file.source() + "' takes " + std::to_string(t.condition) +
                                   "-d text embeddings, but the recognizer '" + mar.file.source() + "' gives " +
                                   std::to_string(mar.config.embed) + ": use the text encoder it was trained on");
}

// A shipped file carries no path of the machine that trained it, so the same recipe gives the same
// bytes from any checkout: the training data directory keeps its last name only.
io::Safetensors without_paths(io::Safetensors file) {
  const auto options = file.metadata.find("train.options");
  if (options == file.metadata.end()) return file;
  nlohmann::json o = nlohmann::json::parse(options->second, nullptr, false);
  if (o.is_object() && o.contains("data") && o["data"].is_string())
    o["data"] = std::filesystem::path(o["data"].get<std::string>()).filename().string();
  if (!o.is_discarded()) options->second = o.dump();
  return file;
}

}  // namespace

LoadedModels load_bundle(Context& ctx, const BundleFiles& files) {
  LoadedModels m;
  m.ae_checkpoint = read_bundle_ae(files.ae);
  m.mar_checkpoint = read_bundle_recognizer(files.recognizer);
  m.generator_checkpoint = read_bundle_generator(files.generator);
  check_fit(m.ae_checkpoint, m.mar_checkpoint, m.generator_checkpoint);
  m.cfg_scale = bundled_cfg_scale(m.generator_checkpoint);
  m.ae = train::load_autoencoder(ctx, m.ae_checkpoint);
  m.mar = train::load_recognizer(ctx, m.mar_checkpoint);
  m.generator = train::load_generator(ctx, m.generator_checkpoint);
  if (m.generator_checkpoint.has_length_predictor)
    m.length_predictor = train::load_length_predictor(ctx, m.generator_checkpoint);
  return m;
}

std::vector<std::string> pack_bundle(const BundleFiles& checkpoints, const std::string& directory,
                                     io::FloatStorage storage, std::optional<float> cfg_scale) {
  require(!cfg_scale || std::isfinite(*cfg_scale), "bundle: --cfg must be finite");
  for (const auto& [flag, path] : {std::pair{"--ae", checkpoints.ae}, {"--recognizer", checkpoints.recognizer},
                                   {"--generator", checkpoints.generator}})
    require(!path.empty(), std::string("bundle: give ") + flag + " CHECKPOINT.safetensors");
  const auto ae = train::read_ae_checkpoint(checkpoints.ae);
  const auto mar = train::read_mar_checkpoint(checkpoints.recognizer);
  const auto gen = train::read_gen_checkpoint(checkpoints.generator);
  check_fit(ae, mar, gen);
  io::Safetensors parts[] = {without_paths(train::inference_weights(ae.file)),
                             without_paths(train::inference_weights(mar.file)),
                             without_paths(train::inference_weights(gen.file))};
  for (auto& part : parts) part.store_floats_as(storage);
  if (cfg_scale) parts[2].metadata[kSamplingKey] = nlohmann::json{{"cfg_scale", *cfg_scale}}.dump();
  bundled_cfg_scale(gen);  // an input bundle's malformed scale fails here, not at loading
  // The generator's sources become the bundle's own files, named and digested as shipped.
  for (const auto& [key, part] : {std::pair{"ae", 0}, {"text_encoder", 1}}) {
    nlohmann::json source = nlohmann::json::parse(parts[2].meta(key));
    source["path"] = std::string(kPartNames[part]) + ".safetensors";
    source["digest"] = train::digest_bytes(parts[part].serialize());
    parts[2].metadata[key] = source.dump();
  }
  std::vector<std::string> written;
  for (int i = 0; i < 3; ++i) {
    const std::string path = (std::filesystem::path(directory) / (std::string(kPartNames[i]) + ".safetensors")).string();
    train::write_checkpoint(path, parts[i]);
    written.push_back(path);
  }
  return written;
}

}  // namespace coamd::generate
