#include "models/pooled_encoder.h"

#include "models/slots.h"
#include "ops/concat.h"
#include "ops/dropout.h"
#include "ops/elementwise.h"
#include "ops/layernorm.h"
#include "ops/linear.h"
#include "ops/sinusoidal.h"
#include "runtime/error.h"

namespace coamd::models {
namespace {

std::string layer_prefix(const std::string& prefix, int i) {
  return prefix + "layer" + std::to_string(i) + ".";
}

}  // namespace

std::vector<Slot<PooledEncoder::Buffers>> PooledEncoder::buffer_slots(int64_t B, int64_t L,
                                                                      int64_t W, int64_t E) {
  const Shape tokens{B, L + 1, W}, row{B, W};
  using S = Buffers;
  return {{&S::input, "input", {B, L, W}},         {&S::ones, "ones", {B, 1}},
          {&S::positions, "positions", tokens},    {&S::cat, "query + input", tokens},
          {&S::query_in, "query broadcast", row},  {&S::rest, "token rows", {B, L * W}},
          {&S::h0, "h0", tokens},                  {&S::pooled, "pooled", row},
          {&S::mean, "mean", {B}},                 {&S::rstd, "rstd", {B}},
          {&S::normed, "normed", row},             {&S::out, "out", {B, E}},
          {&S::d_normed, "d_normed", row},         {&S::d_pooled, "d_pooled", row},
          {&S::zeros, "zeros", {B, L * W}},        {&S::d_h, "d_h", tokens},
          {&S::d_query_in, "d_query broadcast", row}, {&S::d_input, "d_input", {B, L, W}},
          {&S::lengths, "lengths", {B}, DType::i32}};
}

int pooled_encoder_dropout_sites(const PooledEncoderConfig& config) {
  return 1 + config.layers * kEncoderLayerDropoutSites;
}

void pooled_encoder_declare(ParamStore& store, const std::string& prefix,
                            const PooledEncoderConfig& config) {
  require(config.layers > 0 && config.out > 0,
          "pooled_encoder: layers and the output size must be positive");
  const int64_t W = config.width(), E = config.out;
  store.add(prefix + "query", {W});
  for (int i = 0; i < config.layers; ++i)
    encoder_layer_declare(store, layer_prefix(prefix, i), config.layer);
  store.add(prefix + "norm.weight", {W});
  store.add(prefix + "norm.bias", {W});
  store.add(prefix + "proj.weight", {E, W});
  store.add(prefix + "proj.bias", {E});
}

int64_t pooled_encoder_parameter_count(const PooledEncoderConfig& config) {
  const int64_t W = config.width(), E = config.out;
  return W + config.layers * encoder_layer_parameter_count(config.layer) + 2 * W + E * W + E;
}

PooledEncoder::PooledEncoder(Context& ctx, const PooledEncoderConfig& config,
                             const ParamStore& store, std::string prefix)
    : ctx_(ctx), config_(config), store_(store), prefix_(std::move(prefix)) {}

PooledEncoder::Params PooledEncoder::params(bool grads) const {
  const auto get = [&](const char* name) {
    const size_t i = store_.index_of(prefix_ + name);
    return grads ? store_.grad(i) : store_.param(i);
  };
  return {get("query"), get("norm.weight"), get("norm.bias"), get("proj.weight"), get("proj.bias")};
}

void PooledEncoder::prepare(int batch, int length) {
  require(batch > 0 && length > 0, "pooled_encoder: batch and length must be positive (got " +
                                       std::to_string(batch) + ", " + std::to_string(length) + ")");
  if (batch == batch_ && length == length_) return;
  const int64_t B = batch, L = length, W = config_.width(), E = config_.out;
  const size_t total = config_.layers * encoder_layer_acts_size(config_.layer, batch, length + 1) +
                       encoder_layer_scratch_size(config_.layer, batch, length + 1) +
                       slots_size(buffer_slots(B, L, W, E));
  layers_.clear();
  arena_.reset();
  arena_ = std::make_unique<Arena>(ctx_, total, prefix_ + " activations");
  for (int i = 0; i < config_.layers; ++i)
    layers_.push_back(encoder_layer_acts(*arena_, config_.layer, batch, length + 1));
  scratch_ = encoder_layer_scratch(*arena_, config_.layer, batch, length + 1);
  buf_ = slots_alloc(*arena_, buffer_slots(B, L, W, E), prefix_);
  fill(ctx_, buf_.ones, 1.0f);
  fill(ctx_, buf_.zeros, 0.0f);
  // The positions repeated for every sample, so one add covers the batch.
  const Tensor first = buf_.positions.slice(0, 1).reshaped({L + 1, W});
  ops::sinusoidal_positions(ctx_, first);
  for (int64_t b = 1; b < B; ++b) copy(ctx_, buf_.positions.slice(b, 1), first);
  batch_ = batch;
  length_ = length;
}

const Tensor& PooledEncoder::forward(const std::vector<int>& lengths, bool train, uint64_t seed,
                                     int first_site) {
  require(batch_ > 0, "pooled_encoder: forward before prepare");
  require(static_cast<int>(lengths.size()) == batch_,
          "pooled_encoder: " + std::to_string(lengths.size()) + " lengths for a batch of " +
              std::to_string(batch_));
  std::vector<int32_t> keys(lengths.size());
  for (size_t b = 0; b < lengths.size(); ++b) {
    require(lengths[b] >= 1 && lengths[b] <= length_,
            "pooled_encoder: length " + std::to_string(lengths[b]) + " outside [1, " +
                std::to_string(length_) + "]");
    keys[b] = lengths[b] + 1;  // the query token is always a key
  }
  upload_lengths_(ctx_, buf_.lengths, keys);
  train_ = train, seed_ = seed, first_site_ = first_site;
  const int64_t B = batch_, L = length_, W = config_.width();
  const Params p = params(false);
  // The query token as Linear(1 -> W) of a constant 1: one launch broadcasts it, and the same
  // linear's backward sums its gradient over the batch.
  ops::linear_forward(ctx_, buf_.query_in, buf_.ones, p.query.reshaped({W, 1}), Tensor());
  const Tensor cat_rows = buf_.cat.reshaped({B, (L + 1) * W});
  ops::concat_forward(ctx_, cat_rows, {buf_.query_in, buf_.input.reshaped({B, L * W})});
  ops::add_forward(ctx_, buf_.cat, buf_.cat, buf_.positions);
  ops::dropout_forward(ctx_, buf_.h0, buf_.cat, train ? config_.layer.dropout : 0.0f, seed,
                       encoder_layer_dropout_offset(first_site));
  Tensor h = buf_.h0;
  for (int i = 0; i < config_.layers; ++i) {
    encoder_layer_forward(ctx_, config_.layer, layers_[i],
                          encoder_layer_params(store_, layer_prefix(prefix_, i), false), h,
                          buf_.lengths, train, seed, first_site + 1 + i * kEncoderLayerDropoutSites);
    h = layers_[i].out;
  }
  ops::split_forward(ctx_, {buf_.pooled, buf_.rest}, h.reshaped({B, (L + 1) * W}));
  ops::layernorm_forward(ctx_, buf_.normed, buf_.mean, buf_.rstd, buf_.pooled, p.norm_w, p.norm_b,
                         config_.layer.eps);
  ops::linear_forward(ctx_, buf_.out, buf_.normed, p.proj_w, p.proj_b);
  return buf_.out;
}

const Tensor& PooledEncoder::backward(const Tensor& d_out, bool param_grads) {
  require(batch_ > 0, "pooled_encoder: backward before forward");
  require_shape(d_out, buf_.out.shape, "pooled_encoder backward");
  const int64_t B = batch_, L = length_, W = config_.width();
  const Params p = params(false);
  const Params g = param_grads ? params(true) : Params{};
  ops::linear_backward(ctx_, buf_.d_normed, g.proj_w, g.proj_b, d_out, buf_.normed, p.proj_w);
  ops::layernorm_backward(ctx_, buf_.d_pooled, g.norm_w, g.norm_b, buf_.d_normed, buf_.pooled, buf_.mean, buf_.rstd,
                          p.norm_w);
  ops::concat_forward(ctx_, buf_.d_h.reshaped({B, (L + 1) * W}), {buf_.d_pooled, buf_.zeros});
  for (int i = config_.layers - 1; i >= 0; --i) {
    const std::string lp = layer_prefix(prefix_, i);
    const EncoderLayerParams lg = param_grads ? encoder_layer_params(store_, lp, true)
                                              : EncoderLayerParams{};
    encoder_layer_backward(ctx_, config_.layer, buf_.d_h, lg, scratch_, buf_.d_h, layers_[i],
                           encoder_layer_params(store_, lp, false),
                           i == 0 ? buf_.h0 : layers_[i - 1].out, buf_.lengths, train_, seed_,
                           first_site_ + 1 + i * kEncoderLayerDropoutSites);
  }
  ops::dropout_backward(ctx_, buf_.d_h, buf_.d_h, train_ ? config_.layer.dropout : 0.0f, seed_,
                        encoder_layer_dropout_offset(first_site_));
  ops::concat_backward(ctx_, {buf_.d_query_in, buf_.d_input.reshaped({B, L * W})},
                       buf_.d_h.reshaped({B, (L + 1) * W}));
  if (param_grads)
    ops::linear_backward(ctx_, Tensor(), g.query.reshaped({W, 1}), Tensor(), buf_.d_query_in, buf_.ones,
                         p.query.reshaped({W, 1}));
  return buf_.d_input;
}

}  // namespace coamd::models
