#include "models/evaluator.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "io/json_fields.h"
#include "models/slots.h"
#include "ops/activation.h"
#include "ops/concat.h"
#include "ops/conv1d.h"
#include "ops/dropout.h"
#include "ops/elementwise.h"
#include "ops/gru.h"
#include "ops/layernorm.h"
#include "ops/linear.h"
#include "runtime/error.h"

namespace coamd::models {
namespace {

using ops::Activation;

constexpr int kUnit = EvaluatorConfig::kUnitLength;

std::string gru_name(const std::string& prefix, const char* what, int direction) {
  return prefix + "gru." + what + "_l0" + (direction == 1 ? "_reverse" : "");
}

// The BiGRU head's parameters (names in evaluator.h).
void head_declare(ParamStore& s, const std::string& p, int in, int H, int E) {
  s.add(p + "input_emb.weight", {H, in});
  s.add(p + "input_emb.bias", {H});
  for (int d = 0; d < 2; ++d) {
    s.add(gru_name(p, "weight_ih", d), {3 * H, H});
    s.add(gru_name(p, "weight_hh", d), {3 * H, H});
    s.add(gru_name(p, "bias_ih", d), {3 * H});
    s.add(gru_name(p, "bias_hh", d), {3 * H});
  }
  s.add(p + "hidden", {2, H});
  s.add(p + "output_net.0.weight", {H, 2 * H});
  s.add(p + "output_net.0.bias", {H});
  s.add(p + "output_net.1.weight", {H});
  s.add(p + "output_net.1.bias", {H});
  s.add(p + "output_net.3.weight", {E, H});
  s.add(p + "output_net.3.bias", {E});
}

struct HeadParams {
  Tensor input_w, input_b, hidden, fc_w, fc_b, norm_w, norm_b, proj_w, proj_b;
  ops::GruParams gru[2];
  // Direction d's learned initial state as a weight [H, 1]: Linear(1 -> H) of a constant 1
  // broadcasts it over the batch, and the same linear's backward sums its gradient.
  Tensor initial(int d, int H) const { return hidden.view(size_t(d) * H, {H, 1}, hidden.name + " row"); }
};

HeadParams head_params(const ParamStore& s, const std::string& p, bool grads) {
  const auto get = [&](const std::string& name) {
    const size_t i = s.index_of(name);
    return grads ? s.grad(i) : s.param(i);
  };
  HeadParams h{get(p + "input_emb.weight"),    get(p + "input_emb.bias"),
               get(p + "hidden"),              get(p + "output_net.0.weight"),
               get(p + "output_net.0.bias"),   get(p + "output_net.1.weight"),
               get(p + "output_net.1.bias"),   get(p + "output_net.3.weight"),
               get(p + "output_net.3.bias"),   {}};
  for (int d = 0; d < 2; ++d)
    h.gru[d] = {get(gru_name(p, "weight_ih", d)), get(gru_name(p, "weight_hh", d)),
                get(gru_name(p, "bias_ih", d)), get(gru_name(p, "bias_hh", d))};
  return h;
}

// Activations of one tower: its front end (the movement encoder, or the POS embedding) and the
// BiGRU head. Unused slots of the other tower's front end are simply not listed.
struct Buffers {
  // motion front end
  Tensor motion, conv1, drop1, act1, conv2, drop2, act2, conv_ws, d_act1, d_conv1, d_act2, d_conv2;
  // text front end
  Tensor words, pos, pos_emb;
  // head: x is its input (the movements, or words + POS), d_x the gradient of it
  Tensor x, emb, out_fwd, out_rev, final_fwd, final_rev, gates_fwd, gates_rev, h0_fwd, h0_rev, cat,
      mid, mean, rstd, normed, act, embedding, d_act, d_normed, d_mid, d_cat, d_final_fwd,
      d_final_rev, d_h0, d_emb, d_emb_rev, d_x, gru_ws, lengths, ones;
};

struct HeadDims {
  int64_t B, T, in, H, E;
};

std::vector<Slot<Buffers>> head_slots(const HeadDims& d, const ops::GruShape& gru) {
  using S = Buffers;
  const Shape seq{d.B, d.T, d.H}, row{d.B, d.H}, gates{d.B, d.T, 4 * d.H};
  return {{&S::x, "x", {d.B, d.T, d.in}},    {&S::emb, "emb", seq},
          {&S::out_fwd, "out_fwd", seq},     {&S::out_rev, "out_rev", seq},
          {&S::final_fwd, "final_fwd", row}, {&S::final_rev, "final_rev", row},
          {&S::gates_fwd, "gates_fwd", gates}, {&S::gates_rev, "gates_rev", gates},
          {&S::h0_fwd, "h0_fwd", row},       {&S::h0_rev, "h0_rev", row},
          {&S::cat, "cat", {d.B, 2 * d.H}},  {&S::mid, "mid", row},
          {&S::mean, "mean", {d.B}},         {&S::rstd, "rstd", {d.B}},
          {&S::normed, "normed", row},       {&S::act, "act", row},
          {&S::embedding, "embedding", {d.B, d.E}}, {&S::d_act, "d_act", row},
          {&S::d_normed, "d_normed", row},   {&S::d_mid, "d_mid", row},
          {&S::d_cat, "d_cat", {d.B, 2 * d.H}}, {&S::d_final_fwd, "d_final_fwd", row},
          {&S::d_final_rev, "d_final_rev", row}, {&S::d_h0, "d_h0", row},
          {&S::d_emb, "d_emb", seq},         {&S::d_emb_rev, "d_emb_rev", seq},
          {&S::d_x, "d_x", {d.B, d.T, d.in}},
          {&S::gru_ws, "gru workspace", {int64_t(ops::gru_workspace_size(gru))}},
          {&S::lengths, "lengths", {d.B}, DType::i32}, {&S::ones, "ones", {d.B, 1}}};
}

ops::GruShape gru_shape(const HeadDims& d, int direction) {
  return {int(d.B), int(d.T), int(d.H), int(d.H), direction == 1};
}

void head_forward(Context& ctx, const HeadDims& d, const HeadParams& p, const Buffers& b, float slope,
                  float eps) {
  ops::linear_forward(ctx, b.emb, b.x, p.input_w, p.input_b);
  const Tensor outs[] = {b.out_fwd, b.out_rev}, finals[] = {b.final_fwd, b.final_rev},
               gates[] = {b.gates_fwd, b.gates_rev}, h0s[] = {b.h0_fwd, b.h0_rev};
  for (int dir = 0; dir < 2; ++dir) {
    ops::linear_forward(ctx, h0s[dir], b.ones, p.initial(dir, int(d.H)), Tensor());
    ops::gru_forward(ctx, gru_shape(d, dir), outs[dir], finals[dir], gates[dir], b.gru_ws, b.emb,
                     b.lengths, h0s[dir], p.gru[dir]);
  }
  ops::concat_forward(ctx, b.cat, {b.final_fwd, b.final_rev});
  ops::linear_forward(ctx, b.mid, b.cat, p.fc_w, p.fc_b);
  ops::layernorm_forward(ctx, b.normed, b.mean, b.rstd, b.mid, p.norm_w, p.norm_b, eps);
  ops::activation_forward(ctx, Activation::leaky_relu, b.act, b.normed, slope);
  ops::linear_forward(ctx, b.embedding, b.act, p.proj_w, p.proj_b);
}

// Writes d_x (the gradient of the head's input); parameter gradients accumulate into g.
void head_backward(Context& ctx, const HeadDims& d, const HeadParams& p, const HeadParams& g,
                   const Buffers& b, const Tensor& d_embedding, float slope) {
  require_shape(d_embedding, b.embedding.shape, "evaluator backward");
  ops::linear_backward(ctx, b.d_act, g.proj_w, g.proj_b, d_embedding, b.act, p.proj_w);
  ops::activation_backward(ctx, Activation::leaky_relu, b.d_normed, b.d_act, b.normed, slope);
  ops::layernorm_backward(ctx, b.d_mid, g.norm_w, g.norm_b, b.d_normed, b.mid, b.mean, b.rstd, p.norm_w);
  ops::linear_backward(ctx, b.d_cat, g.fc_w, g.fc_b, b.d_mid, b.cat, p.fc_w);
  ops::concat_backward(ctx, {b.d_final_fwd, b.d_final_rev}, b.d_cat);
  const Tensor outs[] = {b.out_fwd, b.out_rev}, d_finals[] = {b.d_final_fwd, b.d_final_rev},
               gates[] = {b.gates_fwd, b.gates_rev}, h0s[] = {b.h0_fwd, b.h0_rev},
               d_embs[] = {b.d_emb, b.d_emb_rev};
  for (int dir = 0; dir < 2; ++dir) {
    ops::gru_backward(ctx, gru_shape(d, dir), d_embs[dir], b.d_h0, g.gru[dir], b.gru_ws, Tensor(),
                      d_finals[dir], b.emb, b.lengths, h0s[dir], outs[dir], gates[dir], p.gru[dir]);
    ops::linear_backward(ctx, Tensor(), g.initial(dir, int(d.H)), Tensor(), b.d_h0, b.ones,
                         p.initial(dir, int(d.H)));
  }
  ops::axpy(ctx, b.d_emb, b.d_emb_rev, 1.0f);
  ops::linear_backward(ctx, b.d_x, g.input_w, g.input_b, b.d_emb, b.x, p.input_w);
}

// T2M's init_weight (Xavier-normal weights, zero biases) for convolutions and linears; PyTorch's
// GRU default; N(0, 1) initial states; LayerNorm 1 and 0.
void initialise(Context& ctx, const ParamStore& store, uint64_t seed) {
  for (const auto& e : store.entries()) {
    const Tensor t = store.param(e.name);
    const auto ends_with = [&](const std::string& tail) {
      return e.name.size() >= tail.size() &&
             e.name.compare(e.name.size() - tail.size(), tail.size(), tail) == 0;
    };
    if (e.name.find(".gru.") != std::string::npos) {
      const float bound = 1.0f / std::sqrt(static_cast<float>(e.shape[0] / 3));
      ops::uniform_noise(ctx, t, seed, e.offset, -bound, bound);
    } else if (ends_with(".hidden")) {
      ops::gaussian_noise(ctx, t, seed, e.offset, 0.0f, 1.0f);
    } else if (e.name.find("output_net.1.") != std::string::npos) {
      fill(ctx, t, ends_with(".weight") ? 1.0f : 0.0f);
    } else if (ends_with(".bias")) {
      fill(ctx, t, 0.0f);
    } else {
      // [out, in] or a convolution's [out, K, in]: fans (in, out) times K.
      const int64_t taps = e.shape.size() == 3 ? e.shape[1] : 1;
      const double fans = double(taps) * (e.shape.back() + e.shape[0]);
      ops::gaussian_noise(ctx, t, seed, e.offset, 0.0f, static_cast<float>(std::sqrt(2.0 / fans)));
    }
  }
}

std::vector<int32_t> checked_lengths(const char* what, const std::vector<int>& lengths, int batch,
                                     int lo, int hi, int divisor) {
  require(static_cast<int>(lengths.size()) == batch,
          std::string("evaluator: ") + std::to_string(lengths.size()) + " " + what +
              " lengths for a batch of " + std::to_string(batch));
  std::vector<int32_t> steps(lengths.size());
  for (size_t b = 0; b < lengths.size(); ++b) {
    require(lengths[b] >= lo && lengths[b] <= hi,
            std::string("evaluator: ") + what + " length " + std::to_string(lengths[b]) +
                " of sample " + std::to_string(b) + " outside [" + std::to_string(lo) + ", " +
                std::to_string(hi) + "]");
    steps[b] = lengths[b] / divisor;
  }
  return steps;
}

int batch_of(const char* what, size_t values, int64_t per_sample) {
  require(per_sample > 0 && values > 0 && values % size_t(per_sample) == 0,
          std::string("evaluator: ") + what + " holds " + std::to_string(values) +
              " values, not a multiple of " + std::to_string(per_sample));
  return static_cast<int>(values / size_t(per_sample));
}

uint64_t dropout_offset(int site) { return static_cast<uint64_t>(site) << 40; }

// The movement encoder's convolutions: kernel 4, stride 2, padding 1 (halving the frames).
ops::Conv1dShape movement_conv(int batch, int frames, int in, int out) {
  return {batch, frames, in, out, 4, 2, 1, 1};
}

}  // namespace

void EvaluatorConfig::check() const {
  require(motion_dim > 0 && movement > 0 && motion_hidden > 0 && word > 0 && pos > 0 &&
              text_hidden > 0 && embedding > 0,
          "evaluator: every width must be positive");
  require(dropout >= 0 && dropout < 1, "evaluator: dropout must be in [0, 1)");
}

EvaluatorConfig EvaluatorConfig::preset(const std::string& name) {
  EvaluatorConfig c;
  const int width = name == "tiny" ? 64 : name == "small" ? 256 : 0;
  if (width > 0) {
    c.movement = c.motion_hidden = c.text_hidden = c.embedding = width;
  } else if (name != "paper") {
    fail(Status::invalid_argument, "evaluator: unknown preset '" + name + "' (tiny, small, paper)");
  }
  return c;
}

std::string EvaluatorConfig::to_json() const {
  return nlohmann::json{{"motion_dim", motion_dim}, {"movement", movement}, {"motion_hidden", motion_hidden},
                        {"word", word},         {"pos", pos},           {"text_hidden", text_hidden},
                        {"embedding", embedding}, {"dropout", dropout},  {"slope", slope},
                        {"eps", eps}}
      .dump();
}

EvaluatorConfig EvaluatorConfig::from_json(const std::string& text) {
  EvaluatorConfig c;
  try {
    const std::string what = "evaluator config";
    const auto j = nlohmann::json::parse(text);
    c.motion_dim = io::json_field(j, "motion_dim", c.motion_dim, what);
    c.movement = io::json_field(j, "movement", c.movement, what);
    c.motion_hidden = io::json_field(j, "motion_hidden", c.motion_hidden, what);
    c.word = io::json_field(j, "word", c.word, what);
    c.pos = io::json_field(j, "pos", c.pos, what);
    c.text_hidden = io::json_field(j, "text_hidden", c.text_hidden, what);
    c.embedding = io::json_field(j, "embedding", c.embedding, what);
    c.dropout = io::json_field(j, "dropout", c.dropout, what);
    c.slope = io::json_field(j, "slope", c.slope, what);
    c.eps = io::json_field(j, "eps", c.eps, what);
  } catch (const nlohmann::json::exception& e) {
    fail(Status::format_error, std::string("evaluator config JSON: ") + e.what());
  }
  c.check();
  return c;
}

struct Evaluator::Tower {
  std::string prefix;
  HeadDims dims{};
  int frames = 0;  // the motion tower's input frames
  std::unique_ptr<Arena> arena;
  Buffers buf;
  bool has_forward = false, train = false;
  uint64_t seed = 0;
};

namespace {

// The head's forward on the tower's input (b.x filled), and its backward, which writes b.d_x.
const Tensor& tower_forward(Context& ctx, const ParamStore& store, const EvaluatorConfig& c,
                            Evaluator::Tower& t) {
  head_forward(ctx, t.dims, head_params(store, t.prefix, false), t.buf, c.slope, c.eps);
  t.has_forward = true;
  return t.buf.embedding;
}

const Buffers& tower_backward(Context& ctx, const ParamStore& store, const EvaluatorConfig& c,
                              const Evaluator::Tower& t, const Tensor& d_embedding,
                              const char* forward) {
  require(t.has_forward, std::string("evaluator: backward needs an ") + forward + "() first");
  head_backward(ctx, t.dims, head_params(store, t.prefix, false), head_params(store, t.prefix, true),
                t.buf, d_embedding, c.slope);
  return t.buf;
}

}  // namespace

Evaluator::Evaluator(Context& ctx, const EvaluatorConfig& config, uint64_t seed)
    : ctx_(ctx), config_(config), motion_(std::make_unique<Tower>()), text_(std::make_unique<Tower>()) {
  config_.check();
  const int M = config_.movement, E = config_.embedding;
  params_.add("movement.main.0.weight", {M, 4, config_.motion_dim});
  params_.add("movement.main.0.bias", {M});
  params_.add("movement.main.3.weight", {M, 4, M});
  params_.add("movement.main.3.bias", {M});
  params_.add("movement.out_net.weight", {M, M});
  params_.add("movement.out_net.bias", {M});
  head_declare(params_, "motion.", M, config_.motion_hidden, E);
  params_.add("text.pos_emb.weight", {config_.word, config_.pos});
  params_.add("text.pos_emb.bias", {config_.word});
  head_declare(params_, "text.", config_.word, config_.text_hidden, E);
  params_.allocate(ctx);
  params_.zero_grads(ctx);
  initialise(ctx, params_, seed);
  motion_->prefix = "motion.";
  text_->prefix = "text.";
}

Evaluator::~Evaluator() = default;

const Tensor& Evaluator::encode_motion(const std::vector<float>& motion, int frames,
                                       const std::vector<int>& lengths, bool train, uint64_t seed) {
  require(frames > 0 && frames % kUnit == 0, "evaluator: motion frames " + std::to_string(frames) +
                                                 " must be a positive multiple of " +
                                                 std::to_string(kUnit));
  const int C = config_.motion_dim, M = config_.movement;
  const int B = batch_of("motion", motion.size(), int64_t{frames} * C);
  const std::vector<int32_t> steps = checked_lengths("motion", lengths, B, kUnit, frames, kUnit);
  Tower& t = *motion_;
  const ops::Conv1dShape c1 = movement_conv(B, frames, C, M), c2 = movement_conv(B, frames / 2, M, M);
  const HeadDims d{B, frames / kUnit, M, config_.motion_hidden, config_.embedding};
  if (!t.arena || t.dims.B != B || t.frames != frames) {
    using S = Buffers;
    const Shape half{B, frames / 2, M}, quarter{B, frames / 4, M};
    std::vector<Slot<S>> slots = head_slots(d, gru_shape(d, 0));
    const int64_t conv_ws = int64_t(std::max(ops::conv1d_workspace_size(c1), ops::conv1d_workspace_size(c2)));
    slots.insert(slots.end(), {{&S::motion, "motion", {B, frames, C}}, {&S::conv1, "conv1", half},
                               {&S::drop1, "drop1", half}, {&S::act1, "act1", half},
                               {&S::conv2, "conv2", quarter}, {&S::drop2, "drop2", quarter},
                               {&S::act2, "act2", quarter}, {&S::conv_ws, "conv workspace", {conv_ws}},
                               {&S::d_act1, "d_act1", half}, {&S::d_conv1, "d_conv1", half},
                               {&S::d_act2, "d_act2", quarter}, {&S::d_conv2, "d_conv2", quarter}});
    t.arena.reset();
    t.arena = std::make_unique<Arena>(ctx_, slots_size(slots), "evaluator motion");
    t.buf = slots_alloc(*t.arena, slots, "evaluator motion");
    fill(ctx_, t.buf.ones, 1.0f);
    t.dims = d;
    t.frames = frames;
  }
  const Buffers& b = t.buf;
  upload(ctx_, b.motion, motion);
  upload(ctx_, b.lengths, steps);
  t.train = train, t.seed = seed;
  const float p = train ? config_.dropout : 0.0f;
  const auto w = [&](const char* name) { return params_.param(std::string("movement.") + name); };
  ops::conv1d_forward(ctx_, c1, b.conv1, b.motion, w("main.0.weight"), w("main.0.bias"), b.conv_ws);
  ops::dropout_forward(ctx_, b.drop1, b.conv1, p, seed, dropout_offset(0));
  ops::activation_forward(ctx_, Activation::leaky_relu, b.act1, b.drop1, config_.slope);
  ops::conv1d_forward(ctx_, c2, b.conv2, b.act1, w("main.3.weight"), w("main.3.bias"), b.conv_ws);
  ops::dropout_forward(ctx_, b.drop2, b.conv2, p, seed, dropout_offset(1));
  ops::activation_forward(ctx_, Activation::leaky_relu, b.act2, b.drop2, config_.slope);
  ops::linear_forward(ctx_, b.x, b.act2, w("out_net.weight"), w("out_net.bias"));
  return tower_forward(ctx_, params_, config_, t);
}

void Evaluator::backward_motion(const Tensor& d_embedding) {
  const Tower& t = *motion_;
  const Buffers& b = tower_backward(ctx_, params_, config_, t, d_embedding, "encode_motion");
  const int B = int(t.dims.B), C = config_.motion_dim, M = config_.movement;
  const float p = t.train ? config_.dropout : 0.0f;
  const auto w = [&](const char* name) { return params_.param(std::string("movement.") + name); };
  const auto g = [&](const char* name) { return params_.grad(std::string("movement.") + name); };
  ops::linear_backward(ctx_, b.d_act2, g("out_net.weight"), g("out_net.bias"), b.d_x, b.act2,
                       w("out_net.weight"));
  ops::activation_backward(ctx_, Activation::leaky_relu, b.d_conv2, b.d_act2, b.drop2, config_.slope);
  ops::dropout_backward(ctx_, b.d_conv2, b.d_conv2, p, t.seed, dropout_offset(1));
  ops::conv1d_backward(ctx_, movement_conv(B, t.frames / 2, M, M), b.d_act1, g("main.3.weight"),
                       g("main.3.bias"), b.d_conv2, b.act1, w("main.3.weight"), b.conv_ws);
  ops::activation_backward(ctx_, Activation::leaky_relu, b.d_conv1, b.d_act1, b.drop1, config_.slope);
  ops::dropout_backward(ctx_, b.d_conv1, b.d_conv1, p, t.seed, dropout_offset(0));
  // The motion is data: no input gradient.
  ops::conv1d_backward(ctx_, movement_conv(B, t.frames, C, M), Tensor(), g("main.0.weight"),
                       g("main.0.bias"), b.d_conv1, b.motion, w("main.0.weight"), b.conv_ws);
}

const Tensor& Evaluator::encode_text(const std::vector<float>& words, const std::vector<float>& pos,
                                     int tokens, const std::vector<int>& lengths) {
  require(tokens > 0, "evaluator: captions need at least one token");
  const int W = config_.word, P = config_.pos;
  const int B = batch_of("word vectors", words.size(), int64_t{tokens} * W);
  require(batch_of("POS one-hots", pos.size(), int64_t{tokens} * P) == B,
          "evaluator: word vectors and POS one-hots differ in batch");
  const std::vector<int32_t> steps = checked_lengths("caption", lengths, B, 1, tokens, 1);
  Tower& t = *text_;
  const HeadDims d{B, tokens, W, config_.text_hidden, config_.embedding};
  if (!t.arena || t.dims.B != B || t.dims.T != tokens) {
    using S = Buffers;
    std::vector<Slot<S>> slots = head_slots(d, gru_shape(d, 0));
    slots.insert(slots.end(), {{&S::words, "words", {B, tokens, W}}, {&S::pos, "pos", {B, tokens, P}},
                               {&S::pos_emb, "pos_emb", {B, tokens, W}}});
    t.arena.reset();
    t.arena = std::make_unique<Arena>(ctx_, slots_size(slots), "evaluator text");
    t.buf = slots_alloc(*t.arena, slots, "evaluator text");
    fill(ctx_, t.buf.ones, 1.0f);
    t.dims = d;
  }
  const Buffers& b = t.buf;
  upload(ctx_, b.words, words);
  upload(ctx_, b.pos, pos);
  upload(ctx_, b.lengths, steps);
  ops::linear_forward(ctx_, b.pos_emb, b.pos, params_.param("text.pos_emb.weight"),
                      params_.param("text.pos_emb.bias"));
  ops::add_forward(ctx_, b.x, b.words, b.pos_emb);
  return tower_forward(ctx_, params_, config_, t);
}

void Evaluator::backward_text(const Tensor& d_embedding) {
  const Buffers& b = tower_backward(ctx_, params_, config_, *text_, d_embedding, "encode_text");
  // Word vectors and POS one-hots are data: only the POS embedding's parameters get gradients.
  ops::linear_backward(ctx_, Tensor(), params_.grad("text.pos_emb.weight"),
                       params_.grad("text.pos_emb.bias"), b.d_x, b.pos,
                       params_.param("text.pos_emb.weight"));
}

}  // namespace coamd::models
