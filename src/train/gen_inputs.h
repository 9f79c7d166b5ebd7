// What the generator trains on, from its frozen networks, computed once and cached on disk:
// the autoencoder latents of every entry, each clip encoded alone at its own length (no zero
// padding: the AE corrupts the frames next to padding), and the text embedding of every caption
// (eval::embed_texts of the recognizer's text tower: unit length, which generation must use too).
// A cache file is named by a digest of the frozen network's checkpoint file and of the data it
// covers, so a changed autoencoder, text encoder or dataset makes (and uses) a new file.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <map>
#include <string>
#include <vector>

#include "data/dataset.h"
#include "train/ae_checkpoint.h"
#include "train/mar_checkpoint.h"

namespace coamd::train {

// 16 hex digits of a 64-bit FNV-1a over bytes; over a file's bytes (Status::io_error naming it).
std::string digest_bytes(const std::string& bytes);
std::string digest_file(const std::string& path);
// Of the entries (names, ranges, captions) and their frames' joint positions, as the generator
// sees them: at most max_frames frames of each.
std::string digest_dataset(const data::Dataset& dataset, int max_frames);

struct EntryLatents {
  int channels = 0;
  std::vector<int> tokens;        // per entry: min(frames, max_frames) / 4 (0: under 4 frames)
  std::vector<int64_t> first;     // per entry: its first row of values
  std::vector<float> values;      // [sum of tokens, channels]
  const float* row(int entry, int token) const {
    return values.data() + (first[entry] + token) * static_cast<int64_t>(channels);
  }
};

struct CaptionEmbeddings {
  int dims = 0;
  std::map<std::string, int> row_of;  // caption text -> row
  std::vector<float> values;          // [captions, dims]
  const float* row(const std::string& caption) const {
    return values.data() + static_cast<int64_t>(row_of.at(caption)) * dims;
  }
};

// Where a cache file of `kind` ("latents-train", "text-val"...) lives: cache_dir/<kind>-<key>.safetensors.
std::string cache_path(const std::string& cache_dir, const std::string& kind, const std::string& key);

// The entries' latents: read from cache_dir when a file of this (autoencoder, data) key is there,
// else encoded (the checkpoint's EMA parameters when it has them; normalised with its statistics;
// entries of one length in batches of up to `batch`) and written atomically, replacing older
// files of the same kind. `cached` (when not null) tells which happened.
EntryLatents entry_latents(Context& ctx, const AeCheckpoint& ae, const std::string& ae_digest,
                           const data::Dataset& dataset, int max_frames, int batch,
                           const std::string& cache_dir, const std::string& kind, bool* cached = nullptr);

// Every caption of the entries through the text encoder, cached in the same way.
CaptionEmbeddings caption_embeddings(Context& ctx, const MarCheckpoint& text, const std::string& text_digest,
                                     const data::Dataset& dataset, const std::string& cache_dir,
                                     const std::string& kind, bool* cached = nullptr);

}  // namespace coamd::train
