// Checkpoints of every network: one safetensors file (io/safetensors.h), written atomically
// (io/atomic_file.h). The layout is shared:
//   tensors   <name>            the parameters of the network's ParamStore, one per entry
//             ema.<name>        their exponential moving average, when the run keeps one
//             optim.m, optim.v  AdamW's moments over the store's flat buffer (padding included)
//             <part>.<name>, ema.<part>.<name>, <part>.optim.m / .v   the same for each further
//                               part trained beside the network (train/loop.h's Trainable::parts)
//   metadata  format            the network and version ("coamd-ae-1"), checked on reading
//             config            the network's config JSON
//             normalization     data::stats_to_json of its input statistics, when it has them
//             train.step        steps taken
//             train.rng         the host generator's state (std::mt19937_64's text form)
//             train.options     JSON object: "seed" and the run's other settings
// A network may add tensors or metadata of its own (a vocabulary, say) beside these. The loop
// (train/loop.h) writes and resumes the training part; models are loaded through the helpers.
#pragma once

#include <cstdint>
#include <functional>
#include <random>
#include <string>

#include "data/normalization.h"
#include "io/safetensors.h"
#include "runtime/context.h"
#include "train/optimizer.h"

namespace coamd::train {

inline constexpr const char* kEmaPrefix = "ema.";

// Reads `path` and checks that its "format" is `format`; Status::format_error naming the file,
// its format and `kind` (what was expected, in words: "an autoencoder checkpoint") otherwise.
io::Safetensors read_checkpoint(const std::string& path, const std::string& format,
                                const std::string& kind);
// The same check on a file already parsed (a model compiled into the library, say).
io::Safetensors check_checkpoint(io::Safetensors file, const std::string& format, const std::string& kind);
// What inference needs of a checkpoint: the parameters (the EMA ones, under the plain names, where
// the run kept an EMA) and the metadata, without the optimizer's moments and the host generator's
// state. A third of a training checkpoint's size; loads like one that never had an EMA.
io::Safetensors inference_weights(const io::Safetensors& file);
// Creates the parent directories, then replaces `path` atomically.
void write_checkpoint(const std::string& path, const io::Safetensors& file);

// A model saved outside the training loop (tests, conversions): what `describe` adds (format,
// config, statistics...), then the store's parameters, written atomically.
void save_model(Context& ctx, const std::string& path, const ParamStore& store,
                const std::function<void(io::Safetensors&)>& describe);

// `flat` (laid out like the store's flat buffers: its parameters, or their EMA) as one tensor per
// entry, named prefix + entry name.
void put_params(Context& ctx, io::Safetensors& file, const ParamStore& store, const Tensor& flat,
                const std::string& prefix = "");
// The reverse; Status::format_error naming the file and the tensor when one is missing or has
// another shape.
void load_params(Context& ctx, const io::Safetensors& file, const ParamStore& store,
                 const Tensor& flat, const std::string& prefix = "");
bool has_ema(const io::Safetensors& file);

// AdamW's moments (prefix + "optim.m" / "optim.v") and step count (train.step).
void put_optimizer(Context& ctx, io::Safetensors& file, const AdamW& optimizer,
                   const std::string& prefix = "");
void load_optimizer(Context& ctx, const io::Safetensors& file, AdamW& optimizer,
                    const std::string& prefix = "");
int64_t checkpoint_step(const io::Safetensors& file);

void put_rng(io::Safetensors& file, const std::mt19937_64& rng);
std::mt19937_64 read_rng(const io::Safetensors& file);

// train.options' "seed": the run's seed, which a resumed run keeps.
uint64_t checkpoint_seed(const io::Safetensors& file);

void put_stats(io::Safetensors& file, const data::NormStats& stats);
// Status::format_error naming the file unless the statistics have the model's `dims`.
data::NormStats read_stats(const io::Safetensors& file, int dims);

}  // namespace coamd::train
