#include "train/gen_inputs.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "data/normalization.h"
#include "eval/recognition.h"
#include "runtime/error.h"
#include "train/checkpoint.h"

namespace coamd::train {
namespace {

namespace fs = std::filesystem;

class Fnv1a {
 public:
  void add(const void* data, size_t bytes) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < bytes; ++i) h_ = (h_ ^ p[i]) * 0x100000001b3ULL;
  }
  void add(const std::string& s) {
    add(s.data(), s.size());
    add("\0", 1);  // "ab" + "c" differs from "a" + "bc"
  }
  std::string hex() const {
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h_));
    return buf;
  }

 private:
  uint64_t h_ = 0xcbf29ce484222325ULL;
};

int used_frames(const data::Entry& e, int max_frames) { return std::min(e.frames, max_frames); }

// The cache file when it is there and holds `key`; a stale or unreadable file is rebuilt.
bool read_cache(const std::string& path, const std::string& key, io::Safetensors& file) {
  if (!fs::exists(path)) return false;
  try {
    file = io::read_safetensors(path);
  } catch (const Error&) {
    return false;
  }
  const auto found = file.metadata.find("key");
  return found != file.metadata.end() && found->second == key;
}

// Writes the cache atomically and removes the other files of its kind (other keys).
void write_cache(const std::string& path, const std::string& kind, io::Safetensors& file, const std::string& key) {
  file.metadata["key"] = key;
  write_checkpoint(path, file);
  std::error_code ignored;
  std::vector<fs::path> stale;
  for (const auto& item : fs::directory_iterator(fs::path(path).parent_path(), ignored)) {
    const std::string name = item.path().filename().string();
    if (item.path() != fs::path(path) && name.rfind(kind + "-", 0) == 0 && item.path().extension() == ".safetensors")
      stale.push_back(item.path());
  }
  for (const fs::path& p : stale) fs::remove(p, ignored);
}

}  // namespace

std::string digest_bytes(const std::string& bytes) {
  Fnv1a h;
  h.add(bytes.data(), bytes.size());
  return h.hex();
}

std::string digest_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(Status::io_error, "cannot read '" + path + "'");
  Fnv1a h;
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    h.add(buf.data(), static_cast<size_t>(in.gcount()));
  }
  return h.hex();
}

std::string digest_dataset(const data::Dataset& d, int max_frames) {
  Fnv1a h;
  h.add(std::to_string(max_frames));
  for (const data::Entry& e : d.entries) {
    h.add(e.name + " " + std::to_string(e.start) + " " + std::to_string(e.frames));
    for (const data::Caption& c : e.captions) h.add(c.text);
    const data::Motion& clip = d.clips[e.clip];
    h.add(clip.at(e.start, 0), sizeof(float) * size_t(used_frames(e, max_frames)) * clip.joints * 3);
  }
  return h.hex();
}

std::string cache_path(const std::string& cache_dir, const std::string& kind, const std::string& key) {
  return (fs::path(cache_dir) / (kind + "-" + key + ".safetensors")).string();
}

EntryLatents entry_latents(Context& ctx, const AeCheckpoint& ae_file, const std::string& ae_digest,
                           const data::Dataset& dataset, int max_frames, int batch, const std::string& cache_dir,
                           const std::string& kind, bool* cached) {
  require(batch > 0 && max_frames >= 4, "generator latents: batch must be positive and max_frames at least 4");
  const int n = static_cast<int>(dataset.entries.size());
  EntryLatents out;
  out.channels = ae_file.config.latent;
  out.tokens.resize(n);
  out.first.resize(n);
  int64_t rows = 0;
  for (int i = 0; i < n; ++i) {
    out.tokens[i] = used_frames(dataset.entries[i], max_frames) / 4;
    out.first[i] = rows;
    rows += out.tokens[i];
  }
  const std::string key = digest_bytes(ae_digest + digest_dataset(dataset, max_frames));
  const std::string path = cache_path(cache_dir, kind, key);
  io::Safetensors file;
  if (read_cache(path, key, file) && file.has("latents") &&
      file.tensor("latents").shape == Shape{rows, out.channels}) {
    out.values = file.f32("latents");
    if (cached) *cached = true;
    return out;
  }
  if (cached) *cached = false;

  const auto ae = load_autoencoder(ctx, ae_file);
  const int dims = ae_file.config.dims();
  out.values.assign(size_t(rows) * out.channels, 0.0f);
  // Entries of one token count share batches, so each is encoded at exactly its own length.
  std::map<int, std::vector<int>> by_tokens;
  for (int i = 0; i < n; ++i)
    if (out.tokens[i] > 0) by_tokens[out.tokens[i]].push_back(i);
  for (const auto& [tokens, members] : by_tokens) {
    const int frames = 4 * tokens;
    for (size_t begin = 0; begin < members.size(); begin += batch) {
      const int b = static_cast<int>(std::min(members.size() - begin, size_t(batch)));
      std::vector<float> x(size_t(b) * frames * dims);
      for (int k = 0; k < b; ++k) {
        const data::Entry& e = dataset.entries[members[begin + k]];
        const float* first = dataset.clips[e.clip].at(e.start, 0);
        std::copy_n(first, size_t(frames) * dims, x.begin() + size_t(k) * frames * dims);
      }
      data::normalize(ae_file.stats, x.data(), int64_t(b) * frames);
      const Tensor input = make_tensor(ctx, {b, frames, dims}, "generator latents.motion");
      upload(ctx, input, x);
      const std::vector<float> z =
          download(ctx, ae->encode_forward(input, std::vector<int>(b, frames), false, 0));
      for (int k = 0; k < b; ++k)
        std::copy_n(z.begin() + size_t(k) * tokens * out.channels, size_t(tokens) * out.channels,
                    out.values.begin() + out.first[members[begin + k]] * out.channels);
    }
  }
  file = io::Safetensors();
  file.put("latents", {rows, out.channels}, out.values);
  write_cache(path, kind, file, key);
  return out;
}

CaptionEmbeddings caption_embeddings(Context& ctx, const MarCheckpoint& text, const std::string& text_digest,
                                     const data::Dataset& dataset, const std::string& cache_dir,
                                     const std::string& kind, bool* cached) {
  std::set<std::string> unique;
  for (const data::Entry& e : dataset.entries)
    for (const data::Caption& c : e.captions) unique.insert(c.text);
  const std::vector<std::string> captions(unique.begin(), unique.end());
  CaptionEmbeddings out;
  out.dims = text.config.embed;
  for (size_t i = 0; i < captions.size(); ++i) out.row_of[captions[i]] = static_cast<int>(i);
  const std::string listed = nlohmann::json(captions).dump();
  const std::string key = digest_bytes(text_digest + listed);
  const std::string path = cache_path(cache_dir, kind, key);
  const Shape shape{static_cast<int64_t>(captions.size()), out.dims};
  io::Safetensors file;
  if (read_cache(path, key, file) && file.has("text") && file.tensor("text").shape == shape) {
    out.values = file.f32("text");
    if (cached) *cached = true;
    return out;
  }
  if (cached) *cached = false;
  if (!captions.empty()) {
    const auto mar = load_recognizer(ctx, text);
    out.values = eval::embed_texts(ctx, *mar, captions).values;
  }
  file = io::Safetensors();
  file.put("text", shape, out.values);
  file.metadata["captions"] = listed;
  write_cache(path, kind, file, key);
  return out;
}

}  // namespace coamd::train
