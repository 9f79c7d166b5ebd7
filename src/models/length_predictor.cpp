#include "models/length_predictor.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "io/json_fields.h"
#include "ops/activation.h"
#include "ops/dropout.h"
#include "ops/info_nce.h"
#include "ops/layernorm.h"
#include "ops/linear.h"
#include "ops/philox.h"
#include "ops/softmax.h"
#include "runtime/error.h"

namespace coamd::models {
namespace {

using ops::Activation;

std::string fc(int i) { return "fc" + std::to_string(i); }
std::string norm(int i) { return "norm" + std::to_string(i); }
// Hidden layer i (of width h) draws its dropout mask from this offset of the pass's stream, from
// sample `first` of the whole batch on.
uint64_t dropout_offset(int i, int first, int h) {
  return (static_cast<uint64_t>(i) << 40) + static_cast<uint64_t>(first) * static_cast<uint64_t>(h);
}

}  // namespace

std::string LengthPredictorConfig::to_json() const {
  return nlohmann::json{{"input", input},     {"hidden", hidden}, {"classes", classes},
                        {"dropout", dropout}, {"slope", slope},   {"eps", eps}}
      .dump();
}

LengthPredictorConfig LengthPredictorConfig::from_json(const std::string& text) {
  LengthPredictorConfig c;
  try {
    const std::string what = "length predictor config";
    const auto j = nlohmann::json::parse(text);
    c.input = io::json_field(j, "input", c.input, what);
    c.hidden = io::json_field(j, "hidden", c.hidden, what);
    c.classes = io::json_field(j, "classes", c.classes, what);
    c.dropout = io::json_field(j, "dropout", c.dropout, what);
    c.slope = io::json_field(j, "slope", c.slope, what);
    c.eps = io::json_field(j, "eps", c.eps, what);
  } catch (const nlohmann::json::exception& e) {
    fail(Status::format_error, std::string("length predictor config JSON: ") + e.what());
  }
  return c;
}

void LengthPredictorConfig::check() const {
  bool widths = input > 0 && classes > 1 && !hidden.empty();
  for (int h : hidden) widths = widths && h > 0;
  require(widths, "length predictor: input, classes (> 1) and every hidden width must be positive");
  require(dropout >= 0 && dropout < 1, "length predictor: dropout must be in [0, 1)");
}

struct LengthPredictor::Impl {
  struct Layer {
    Tensor lin, ln, mean, rstd, act, out, d_lin, d_ln, d_act, d_out;
  };
  int batch = 0;
  std::unique_ptr<Arena> arena;
  std::vector<Layer> layers;
  Tensor text, targets, logits, d_logits, probs, loss;
  bool train = false, has_forward = false;
  uint64_t seed = 0;
  int first = 0;  // the batch's first sample in the whole batch (its dropout draws)
};

LengthPredictor::LengthPredictor(Context& ctx, const LengthPredictorConfig& config, uint64_t seed)
    : ctx_(ctx), config_(config), impl_(std::make_unique<Impl>()) {
  config_.check();
  int in = config_.input;
  for (size_t i = 0; i < config_.hidden.size(); ++i) {
    const int h = config_.hidden[i];
    params_.add(fc(int(i)) + ".weight", {h, in});
    params_.add(fc(int(i)) + ".bias", {h});
    params_.add(norm(int(i)) + ".weight", {h});
    params_.add(norm(int(i)) + ".bias", {h});
    in = h;
  }
  params_.add("out.weight", {config_.classes, in});
  params_.add("out.bias", {config_.classes});
  params_.allocate(ctx);
  params_.zero_grads(ctx);
  for (const auto& e : params_.entries()) {
    const Tensor t = params_.param(e.name);
    if (e.name.rfind("norm", 0) == 0) {
      fill(ctx, t, e.name.find(".weight") != std::string::npos ? 1.0f : 0.0f);
      continue;
    }
    // Weight and bias share the bound 1/sqrt(fan_in) of the weight [out, in].
    const int64_t fan_in = params_.entries()[params_.index_of(e.name.substr(0, e.name.find('.')) + ".weight")].shape[1];
    const float bound = 1.0f / std::sqrt(static_cast<float>(fan_in));
    ops::uniform_noise(ctx, t, seed, e.offset, -bound, bound);
  }
  impl_->loss = make_tensor(ctx, {1}, "length_predictor.loss");
}

LengthPredictor::~LengthPredictor() = default;

void LengthPredictor::run(const std::vector<float>& text, bool train, uint64_t seed, int first) {
  const int C = config_.input;
  require(!text.empty() && text.size() % C == 0,
          "length predictor: text holds " + std::to_string(text.size()) + " values, not a multiple of " +
              std::to_string(C));
  const int B = static_cast<int>(text.size() / C);
  Impl& m = *impl_;
  if (B != m.batch) {
    size_t elements = 0;
    const auto aligned = [](int64_t n) { return (static_cast<size_t>(n) + 63) / 64 * 64; };
    for (int h : config_.hidden) elements += 8 * aligned(int64_t{B} * h) + 2 * aligned(B);
    elements += aligned(int64_t{B} * C) + aligned(B) + 3 * aligned(int64_t{B} * config_.classes);
    m.arena.reset();
    m.arena = std::make_unique<Arena>(ctx_, elements, "length_predictor");
    m.layers.clear();
    for (int h : config_.hidden) {
      Impl::Layer l;
      for (Tensor* t : {&l.lin, &l.ln, &l.act, &l.out, &l.d_lin, &l.d_ln, &l.d_act, &l.d_out})
        *t = m.arena->alloc({B, h}, "length_predictor hidden");
      l.mean = m.arena->alloc({B}, "length_predictor mean");
      l.rstd = m.arena->alloc({B}, "length_predictor rstd");
      m.layers.push_back(l);
    }
    m.text = m.arena->alloc({B, C}, "length_predictor text");
    m.targets = m.arena->alloc({B}, "length_predictor targets", DType::i32);
    m.logits = m.arena->alloc({B, config_.classes}, "length_predictor logits");
    m.d_logits = m.arena->alloc({B, config_.classes}, "length_predictor d_logits");
    m.probs = m.arena->alloc({B, config_.classes}, "length_predictor probabilities");
    m.batch = B;
  }
  upload(ctx_, m.text, text);
  m.train = train;
  m.seed = seed;
  m.first = first;
  const Tensor* x = &m.text;
  const int last = static_cast<int>(config_.hidden.size()) - 1;
  for (int i = 0; i <= last; ++i) {
    const Impl::Layer& l = m.layers[i];
    ops::linear_forward(ctx_, l.lin, *x, params_.param(fc(i) + ".weight"), params_.param(fc(i) + ".bias"));
    ops::layernorm_forward(ctx_, l.ln, l.mean, l.rstd, l.lin, params_.param(norm(i) + ".weight"),
                           params_.param(norm(i) + ".bias"), config_.eps);
    ops::activation_forward(ctx_, Activation::leaky_relu, l.act, l.ln, config_.slope);
    ops::dropout_forward(ctx_, l.out, l.act, train && i < last ? config_.dropout : 0.0f, seed,
                         dropout_offset(i, first, config_.hidden[i]));
    x = &l.out;
  }
  ops::linear_forward(ctx_, m.logits, *x, params_.param("out.weight"), params_.param("out.bias"));
}

void LengthPredictor::forward(const std::vector<float>& text, const std::vector<int>& targets,
                              bool train, uint64_t seed, int first) {
  require(first >= 0, "length predictor: a negative first sample");
  run(text, train, seed, first);
  Impl& m = *impl_;
  require(static_cast<int>(targets.size()) == m.batch,
          "length predictor: " + std::to_string(targets.size()) + " targets for a batch of " +
              std::to_string(m.batch));
  upload(ctx_, m.targets, std::vector<int32_t>(targets.begin(), targets.end()));
  ops::cross_entropy_forward(ctx_, m.loss, m.logits, m.targets);
  m.has_forward = true;
}

Tensor LengthPredictor::loss() const {
  require(impl_->has_forward, "length predictor: loss() needs a forward() first");
  return impl_->loss;
}

float LengthPredictor::read_loss() const { return download(ctx_, loss())[0]; }

void LengthPredictor::backward() {
  Impl& m = *impl_;
  require(m.has_forward, "length predictor: backward() needs a forward() first");
  ops::cross_entropy_backward(ctx_, m.d_logits, m.logits, m.targets, 1.0f);
  const int last = static_cast<int>(config_.hidden.size()) - 1;
  ops::linear_backward(ctx_, m.layers[last].d_out, params_.grad("out.weight"), params_.grad("out.bias"),
                       m.d_logits, m.layers[last].out, params_.param("out.weight"));
  for (int i = last; i >= 0; --i) {
    const Impl::Layer& l = m.layers[i];
    ops::dropout_backward(ctx_, l.d_act, l.d_out, m.train && i < last ? config_.dropout : 0.0f, m.seed,
                          dropout_offset(i, m.first, config_.hidden[i]));
    ops::activation_backward(ctx_, Activation::leaky_relu, l.d_ln, l.d_act, l.ln, config_.slope);
    ops::layernorm_backward(ctx_, l.d_lin, params_.grad(norm(i) + ".weight"), params_.grad(norm(i) + ".bias"),
                            l.d_ln, l.lin, l.mean, l.rstd, params_.param(norm(i) + ".weight"));
    // The text embedding is frozen data: the first layer's input gets no gradient.
    ops::linear_backward(ctx_, i == 0 ? Tensor() : m.layers[i - 1].d_out, params_.grad(fc(i) + ".weight"),
                         params_.grad(fc(i) + ".bias"), l.d_lin, i == 0 ? m.text : m.layers[i - 1].out,
                         params_.param(fc(i) + ".weight"));
  }
}

std::vector<float> LengthPredictor::probabilities(const std::vector<float>& text) {
  run(text, false, 0, 0);
  ops::softmax_forward(ctx_, impl_->probs, impl_->logits, config_.classes);
  return download(ctx_, impl_->probs);
}

int sample_class(const float* p, int classes, float u) {
  double cdf = 0;
  for (int k = 0; k < classes - 1; ++k) {
    cdf += p[k];
    if (u < cdf) return k;
  }
  return classes - 1;
}

std::vector<int> LengthPredictor::sample(const std::vector<float>& text, uint64_t seed) {
  const std::vector<float> p = probabilities(text);
  std::vector<int> classes(impl_->batch);
  for (int b = 0; b < impl_->batch; ++b)
    classes[b] = sample_class(p.data() + size_t(b) * config_.classes, config_.classes,
                              ops::philox::uniform(ops::philox::stream_bits(seed, b)));
  return classes;
}

}  // namespace coamd::models
