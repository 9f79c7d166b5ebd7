#include "models/autoencoder.h"

#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "data/skeleton.h"
#include "io/json_fields.h"
#include "ops/activation.h"
#include "ops/dropout.h"
#include "ops/elementwise.h"
#include "ops/loss.h"
#include "ops/streams.h"
#include "ops/upsample.h"

namespace coamd::models {
namespace {

using ops::Activation;
constexpr int kDownBlocks = 2;  // T -> T/4
constexpr float kSmoothL1Beta = 1.0f;

std::string res_name(const std::string& prefix, int k) { return prefix + ".res" + std::to_string(k); }
std::string block_name(const char* prefix, int i) { return std::string(prefix) + std::to_string(i); }

}  // namespace

AeConfig AeConfig::preset(const std::string& name) {
  AeConfig c;
  if (name == "tiny")
    c.width = c.latent = 64;
  else if (name == "small")
    c.width = c.latent = 256;
  else if (name == "paper")
    c.width = c.latent = 512;
  else
    fail(Status::invalid_argument, "autoencoder: unknown preset '" + name + "' (tiny, small, paper)");
  return c;
}

std::string AeConfig::to_json() const {
  return nlohmann::json{{"width", width},   {"latent", latent},
                        {"joints", joints}, {"depth", depth},
                        {"dilation_growth", dilation_growth}, {"dropout", dropout},
                        {"skeleton", skeleton}, {"loss", loss}}
      .dump();
}

ops::Regression AeConfig::loss_kind() const {
  if (loss == "l1") return ops::Regression::l1;
  if (loss == "smooth_l1") return ops::Regression::smooth_l1;
  fail(Status::invalid_argument, "autoencoder loss '" + loss + "' is not l1 or smooth_l1");
}

AeConfig AeConfig::from_json(const std::string& text) {
  AeConfig c;
  try {
    const std::string what = "autoencoder config";
    const auto j = nlohmann::json::parse(text);
    c.width = io::json_field(j, "width", c.width, what);
    c.latent = io::json_field(j, "latent", c.latent, what);
    c.joints = io::json_field(j, "joints", c.joints, what);
    c.depth = io::json_field(j, "depth", c.depth, what);
    c.dilation_growth = io::json_field(j, "dilation_growth", c.dilation_growth, what);
    c.dropout = io::json_field(j, "dropout", c.dropout, what);
    c.skeleton = io::json_field(j, "skeleton", c.skeleton, what);
    c.loss = io::json_field(j, "loss", c.loss, what);
  } catch (const nlohmann::json::exception& e) {
    fail(Status::format_error, std::string("autoencoder config JSON: ") + e.what());
  }
  return c;
}

std::vector<int> ae_dilations(const AeConfig& c) {
  std::vector<int> d(c.depth);
  int v = 1;
  for (int k = c.depth - 1; k >= 0; --k, v *= c.dilation_growth) d[k] = v;
  return d;
}

std::vector<AeConv> ae_convs(const AeConfig& c) {
  const int W = c.width, D = c.latent, F = c.dims();
  std::vector<AeConv> convs;
  auto resnet = [&](const std::string& prefix, int div) {
    const std::vector<int> dil = ae_dilations(c);
    for (int k = 0; k < c.depth; ++k) {
      convs.push_back({res_name(prefix, k) + ".conv1", W, W, 3, 1, dil[k], dil[k], div});
      convs.push_back({res_name(prefix, k) + ".conv2", W, W, 1, 1, 0, 1, div});
    }
  };
  for (const char* s : {"enc.stem.joint", "enc.stem.bone", "enc.stem.motion"})
    convs.push_back({s, F, W, 3, 1, 1, 1, 1});
  for (int i = 0; i < kDownBlocks; ++i) {
    convs.push_back({block_name("enc.down", i) + ".conv", W, W, 4, 2, 1, 1, 1 << i});
    resnet(block_name("enc.down", i), 2 << i);
  }
  const int low = 1 << kDownBlocks;
  convs.push_back({"enc.out", W, D, 3, 1, 1, 1, low});
  convs.push_back({"dec.in", D, W, 3, 1, 1, 1, low});
  for (int i = 0; i < kDownBlocks; ++i) {
    resnet(block_name("dec.up", i), low >> i);
    convs.push_back({block_name("dec.up", i) + ".conv", W, W, 3, 1, 1, 1, low >> (i + 1)});
  }
  convs.push_back({"dec.mid", W, W, 3, 1, 1, 1, 1});
  convs.push_back({"dec.out", W, F, 3, 1, 1, 1, 1});
  return convs;
}

// Activations and their gradients live in two arenas under the same names; the network's
// structure is walked by the pass functions below.
struct Autoencoder::Impl {
  struct Conv {
    AeConv spec;
    size_t weight, bias;
  };
  std::map<std::string, Conv> convs;
  std::unique_ptr<Arena> act_arena, grad_arena;
  std::map<std::string, Tensor> act, grad;
  Tensor workspace, lengths, mask_joint, mask_motion, bone_ref;
  // Masks and lengths change with every batch: uploaded without waiting for the device.
  StagedUpload<float> upload_mask_joint, upload_mask_motion;
  StagedUpload<int32_t> upload_lengths;
  Tensor loss_joint, loss_bone, loss_motion;
  Tensor x, z;  // the inputs of the last encode / decode pass
  bool train = false;
  uint64_t seed = 0;

  const Tensor& A(const std::string& n) const { return act.at(n); }
  const Tensor& G(const std::string& n) const { return grad.at(n); }
};

Autoencoder::Autoencoder(Context& ctx, const AeConfig& config, uint64_t seed)
    : ctx_(ctx), config_(config), impl_(std::make_unique<Impl>()) {
  require(config.width > 0 && config.latent > 0 && config.joints > 0 && config.depth > 0 &&
              config.dilation_growth > 0,
          "autoencoder: width, latent, joints, depth and dilation_growth must be positive");
  require(config.dropout >= 0 && config.dropout < 1, "autoencoder: dropout must be in [0, 1)");
  const data::Skeleton& skeleton = data::skeleton_by_name(config.skeleton);
  require(skeleton.num_joints() == config.joints,
          "autoencoder: skeleton '" + config.skeleton + "' has " +
              std::to_string(skeleton.num_joints()) + " joints, the config " +
              std::to_string(config.joints));
  for (const AeConv& c : ae_convs(config)) {
    const size_t w = params_.add(c.name + ".weight", {c.channels_out, c.kernel, c.channels_in});
    const size_t b = params_.add(c.name + ".bias", {c.channels_out});
    impl_->convs.emplace(c.name, Impl::Conv{c, w, b});
  }
  params_.allocate(ctx);
  // PyTorch's Conv1d reset_parameters: kaiming_uniform(a = sqrt 5) is U(+-1/sqrt(fan_in)), and
  // the bias uses the same bound. Entries are drawn in declaration order from one generator.
  std::mt19937_64 rng(seed);
  for (const AeConv& c : ae_convs(config)) {
    const Impl::Conv& conv = impl_->convs.at(c.name);
    const float bound = 1.0f / std::sqrt(static_cast<float>(c.channels_in * c.kernel));
    std::uniform_real_distribution<float> dist(-bound, bound);
    for (size_t index : {conv.weight, conv.bias}) {
      const Tensor t = params_.param(index);
      std::vector<float> values(static_cast<size_t>(t.numel()));
      for (float& v : values) v = dist(rng);
      upload(ctx, t, values);
    }
  }
  params_.zero_grads(ctx);
  impl_->bone_ref = make_tensor(ctx, {config.joints}, "ae.bone_ref", DType::i32);
  upload(ctx, impl_->bone_ref, std::vector<int32_t>(skeleton.bone_ref.begin(), skeleton.bone_ref.end()));
  for (Tensor* t : {&impl_->loss_joint, &impl_->loss_bone, &impl_->loss_motion})
    *t = make_tensor(ctx, {1}, "ae.loss");
}

Autoencoder::~Autoencoder() = default;

void Autoencoder::prepare(int batch, int frames) {
  require(batch > 0 && frames > 0 && frames % (1 << kDownBlocks) == 0,
          "autoencoder: batch must be positive and frames a positive multiple of 4 (got batch " +
              std::to_string(batch) + ", frames " + std::to_string(frames) + ")");
  if (batch == batch_ && frames == frames_) return;
  Impl& m = *impl_;
  const int64_t B = batch, T = frames, W = config_.width, D = config_.latent, F = config_.dims();
  std::vector<std::pair<std::string, Shape>> shapes;
  auto add = [&](const std::string& n, int64_t length, int64_t channels) {
    shapes.push_back({n, {B, length, channels}});
  };
  auto resnet = [&](const std::string& prefix, int64_t length) {
    for (int k = 0; k < config_.depth; ++k)
      for (const char* part : {".a", ".c1", ".r", ".c2", ".out"}) add(res_name(prefix, k) + part, length, W);
  };
  add("bone", T, F);
  add("motion", T, F);
  for (const char* s : {"enc.stem.joint", "enc.stem.bone", "enc.stem.motion", "fused", "h0"}) add(s, T, W);
  for (int i = 0; i < kDownBlocks; ++i) {
    add(block_name("enc.down", i) + ".conv", T >> (i + 1), W);
    resnet(block_name("enc.down", i), T >> (i + 1));
  }
  const int64_t L = T >> kDownBlocks;
  add("z", L, D);
  add("dec.in", L, W);
  add("dec.in.relu", L, W);
  for (int i = 0; i < kDownBlocks; ++i) {
    resnet(block_name("dec.up", i), L << i);
    add(block_name("dec.up", i) + ".upsample", L << (i + 1), W);
    add(block_name("dec.up", i) + ".conv", L << (i + 1), W);
  }
  add("dec.mid", T, W);
  add("dec.mid.relu", T, W);
  add("y", T, F);
  add("y.bone", T, F);
  add("y.motion", T, F);

  // Arena::alloc rounds every view up to 64 elements.
  const auto aligned = [](int64_t n) { return (static_cast<size_t>(n) + 63) / 64 * 64; };
  size_t elements = 0, workspace = 1;
  for (const auto& s : shapes) elements += aligned(shape_numel(s.second));
  for (const auto& c : m.convs)
    workspace = std::max(workspace, ops::conv1d_workspace_size(c.second.spec.shape(batch, frames)));
  const size_t extras = aligned(static_cast<int64_t>(workspace)) + 2 * aligned(B * T) + aligned(B);
  m.act.clear();
  m.grad.clear();
  m.act_arena.reset();
  m.grad_arena.reset();
  m.act_arena = std::make_unique<Arena>(ctx_, elements + extras, "ae.activations");
  m.grad_arena = std::make_unique<Arena>(ctx_, elements, "ae.gradients");
  for (const auto& [name, shape] : shapes) {
    m.act[name] = m.act_arena->alloc(shape, name);
    m.grad[name] = m.grad_arena->alloc(shape, "d_" + name);
  }
  m.workspace = m.act_arena->alloc({static_cast<int64_t>(workspace)}, "ae.workspace");
  m.mask_joint = m.act_arena->alloc({B * T}, "ae.mask_joint");
  m.mask_motion = m.act_arena->alloc({B * T}, "ae.mask_motion");
  m.lengths = m.act_arena->alloc({B}, "ae.lengths", DType::i32);
  batch_ = batch;
  frames_ = frames;
}

namespace {

// The pass helpers: one place that knows how a named conv / residual stack runs forward and back.
struct Passes {
  Context& ctx;
  const AeConfig& config;
  ParamStore& params;
  Autoencoder::Impl& m;
  int batch, frames;

  float dropout() const { return m.train ? config.dropout : 0.0f; }

  void conv_forward(const std::string& name, const Tensor& out, const Tensor& in) {
    const auto& c = m.convs.at(name);
    ops::conv1d_forward(ctx, c.spec.shape(batch, frames), out, in, params.param(c.weight),
                        params.param(c.bias), m.workspace);
  }
  void conv_backward(const std::string& name, const Tensor& d_in, const Tensor& d_out,
                     const Tensor& in) {
    const auto& c = m.convs.at(name);
    ops::conv1d_backward(ctx, c.spec.shape(batch, frames), d_in, params.grad(c.weight),
                         params.grad(c.bias), d_out, in, params.param(c.weight), m.workspace);
  }

  // Resnet1D over h; blocks numbered from first_block for the dropout stream. Returns the output.
  Tensor resnet_forward(const std::string& prefix, Tensor h, int first_block) {
    for (int k = 0; k < config.depth; ++k) {
      const std::string p = res_name(prefix, k);
      ops::activation_forward(ctx, Activation::relu, m.A(p + ".a"), h);
      conv_forward(p + ".conv1", m.A(p + ".c1"), m.A(p + ".a"));
      ops::activation_forward(ctx, Activation::relu, m.A(p + ".r"), m.A(p + ".c1"));
      conv_forward(p + ".conv2", m.A(p + ".c2"), m.A(p + ".r"));
      ops::dropout_add_forward(ctx, m.A(p + ".out"), h, m.A(p + ".c2"), dropout(), m.seed,
                               ae_dropout_offset(first_block + k));
      h = m.A(p + ".out");
    }
    return h;
  }
  // d_h_in (overwritten) from the gradient of the stack's output; h_in is the stack's input.
  void resnet_backward(const std::string& prefix, const Tensor& d_h_in, const Tensor& h_in,
                       int first_block) {
    for (int k = config.depth - 1; k >= 0; --k) {
      const std::string p = res_name(prefix, k);
      const Tensor& in = k == 0 ? h_in : m.A(res_name(prefix, k - 1) + ".out");
      const Tensor& d_in = k == 0 ? d_h_in : m.G(res_name(prefix, k - 1) + ".out");
      const Tensor& d_out = m.G(p + ".out");
      ops::dropout_backward(ctx, m.G(p + ".c2"), d_out, dropout(), m.seed,
                            ae_dropout_offset(first_block + k));
      conv_backward(p + ".conv2", m.G(p + ".r"), m.G(p + ".c2"), m.A(p + ".r"));
      ops::activation_backward(ctx, Activation::relu, m.G(p + ".c1"), m.G(p + ".r"), m.A(p + ".c1"));
      conv_backward(p + ".conv1", m.G(p + ".a"), m.G(p + ".c1"), m.A(p + ".a"));
      ops::activation_backward(ctx, Activation::relu, d_in, m.G(p + ".a"), in);
      ops::axpy(ctx, d_in, d_out, 1.0f);  // the skip connection
    }
  }
};

}  // namespace

Tensor Autoencoder::encode_forward(const Tensor& x, const std::vector<int>& lengths, bool train,
                                   uint64_t dropout_seed) {
  require(x.rank() == 3 && x.dim(2) == config_.dims(),
          "autoencoder: input '" + x.name + "' " + shape_string(x.shape) + " must be [batch, frames, " +
              std::to_string(config_.dims()) + "]");
  const int B = static_cast<int>(x.dim(0)), T = static_cast<int>(x.dim(1));
  require(static_cast<int>(lengths.size()) == B,
          "autoencoder: " + std::to_string(lengths.size()) + " lengths for a batch of " + std::to_string(B));
  for (int len : lengths)
    require(len >= 1 && len <= T, "autoencoder: length " + std::to_string(len) + " outside [1, " +
                                      std::to_string(T) + "]");
  prepare(B, T);
  Impl& m = *impl_;
  m.x = x;
  m.train = train;
  m.seed = dropout_seed;
  std::vector<float> mj(static_cast<size_t>(B) * T, 0.0f), mm(mj.size(), 0.0f);
  for (int b = 0; b < B; ++b)
    for (int t = 0; t < lengths[b]; ++t) {
      mj[size_t(b) * T + t] = 1.0f;
      mm[size_t(b) * T + t] = t > 0 ? 1.0f : 0.0f;
    }
  m.upload_mask_joint(ctx_, m.mask_joint, mj);
  m.upload_mask_motion(ctx_, m.mask_motion, mm);
  m.upload_lengths(ctx_, m.lengths, std::vector<int32_t>(lengths.begin(), lengths.end()));

  Passes p{ctx_, config_, params_, m, B, T};
  ops::streams_forward(ctx_, m.A("bone"), m.A("motion"), x, m.lengths, m.bone_ref);
  p.conv_forward("enc.stem.joint", m.A("enc.stem.joint"), x);
  p.conv_forward("enc.stem.bone", m.A("enc.stem.bone"), m.A("bone"));
  p.conv_forward("enc.stem.motion", m.A("enc.stem.motion"), m.A("motion"));
  ops::add_forward(ctx_, m.A("fused"), m.A("enc.stem.joint"), m.A("enc.stem.bone"));
  ops::add_forward(ctx_, m.A("fused"), m.A("fused"), m.A("enc.stem.motion"));
  ops::scale_forward(ctx_, m.A("fused"), m.A("fused"), 1.0f / 3.0f);
  ops::activation_forward(ctx_, Activation::relu, m.A("h0"), m.A("fused"));
  Tensor h = m.A("h0");
  for (int i = 0; i < kDownBlocks; ++i) {
    const std::string b = block_name("enc.down", i);
    p.conv_forward(b + ".conv", m.A(b + ".conv"), h);
    h = p.resnet_forward(b, m.A(b + ".conv"), i * config_.depth);
  }
  p.conv_forward("enc.out", m.A("z"), h);
  return m.A("z");
}

void Autoencoder::encode_backward(const Tensor& d_z) {
  Impl& m = *impl_;
  require_shape(d_z, m.A("z").shape, "autoencoder encode_backward");
  Passes p{ctx_, config_, params_, m, batch_, frames_};
  const auto last = [&](int i) {
    return m.A(res_name(block_name("enc.down", i), config_.depth - 1) + ".out");
  };
  const auto d_last = [&](int i) {
    return m.G(res_name(block_name("enc.down", i), config_.depth - 1) + ".out");
  };
  p.conv_backward("enc.out", d_last(kDownBlocks - 1), d_z, last(kDownBlocks - 1));
  for (int i = kDownBlocks - 1; i >= 0; --i) {
    const std::string b = block_name("enc.down", i);
    p.resnet_backward(b, m.G(b + ".conv"), m.A(b + ".conv"), i * config_.depth);
    const Tensor& in = i == 0 ? m.A("h0") : last(i - 1);
    const Tensor& d_in = i == 0 ? m.G("h0") : d_last(i - 1);
    p.conv_backward(b + ".conv", d_in, m.G(b + ".conv"), in);
  }
  ops::activation_backward(ctx_, Activation::relu, m.G("fused"), m.G("h0"), m.A("fused"));
  ops::scale_forward(ctx_, m.G("fused"), m.G("fused"), 1.0f / 3.0f);
  // The streams are data: only the stems' parameters need gradients.
  p.conv_backward("enc.stem.joint", Tensor{}, m.G("fused"), m.x);
  p.conv_backward("enc.stem.bone", Tensor{}, m.G("fused"), m.A("bone"));
  p.conv_backward("enc.stem.motion", Tensor{}, m.G("fused"), m.A("motion"));
}

Tensor Autoencoder::decode_forward(const Tensor& z, bool train, uint64_t dropout_seed) {
  const int down = 1 << kDownBlocks;
  require(z.rank() == 3 && z.dim(2) == config_.latent,
          "autoencoder: latent '" + z.name + "' " + shape_string(z.shape) + " must be [batch, frames/4, " +
              std::to_string(config_.latent) + "]");
  prepare(static_cast<int>(z.dim(0)), static_cast<int>(z.dim(1)) * down);
  Impl& m = *impl_;
  m.z = z;
  m.train = train;
  m.seed = dropout_seed;
  Passes p{ctx_, config_, params_, m, batch_, frames_};
  p.conv_forward("dec.in", m.A("dec.in"), z);
  ops::activation_forward(ctx_, Activation::relu, m.A("dec.in.relu"), m.A("dec.in"));
  Tensor h = m.A("dec.in.relu");
  for (int i = 0; i < kDownBlocks; ++i) {
    const std::string b = block_name("dec.up", i);
    h = p.resnet_forward(b, h, (kDownBlocks + i) * config_.depth);
    ops::upsample2x_forward(ctx_, m.A(b + ".upsample"), h);
    p.conv_forward(b + ".conv", m.A(b + ".conv"), m.A(b + ".upsample"));
    h = m.A(b + ".conv");
  }
  p.conv_forward("dec.mid", m.A("dec.mid"), h);
  ops::activation_forward(ctx_, Activation::relu, m.A("dec.mid.relu"), m.A("dec.mid"));
  p.conv_forward("dec.out", m.A("y"), m.A("dec.mid.relu"));
  return m.A("y");
}

Tensor Autoencoder::decode_backward(const Tensor& d_y) {
  Impl& m = *impl_;
  require_shape(d_y, m.A("y").shape, "autoencoder decode_backward");
  Passes p{ctx_, config_, params_, m, batch_, frames_};
  const std::string top = block_name("dec.up", kDownBlocks - 1) + ".conv";
  p.conv_backward("dec.out", m.G("dec.mid.relu"), d_y, m.A("dec.mid.relu"));
  ops::activation_backward(ctx_, Activation::relu, m.G("dec.mid"), m.G("dec.mid.relu"), m.A("dec.mid"));
  p.conv_backward("dec.mid", m.G(top), m.G("dec.mid"), m.A(top));
  for (int i = kDownBlocks - 1; i >= 0; --i) {
    const std::string b = block_name("dec.up", i);
    const std::string res_out = res_name(b, config_.depth - 1) + ".out";
    p.conv_backward(b + ".conv", m.G(b + ".upsample"), m.G(b + ".conv"), m.A(b + ".upsample"));
    ops::upsample2x_backward(ctx_, m.G(res_out), m.G(b + ".upsample"));
    const std::string in = i == 0 ? "dec.in.relu" : block_name("dec.up", i - 1) + ".conv";
    p.resnet_backward(b, m.G(in), m.A(in), (kDownBlocks + i) * config_.depth);
  }
  ops::activation_backward(ctx_, Activation::relu, m.G("dec.in"), m.G("dec.in.relu"), m.A("dec.in"));
  p.conv_backward("dec.in", m.G("z"), m.G("dec.in"), m.z);
  return m.G("z");
}

AeLoss Autoencoder::forward(const Tensor& x, const std::vector<int>& lengths, bool train,
                            uint64_t dropout_seed) {
  forward_enqueue(x, lengths, train, dropout_seed);
  const Impl& m = *impl_;
  AeLoss loss;
  loss.joint = download(ctx_, m.loss_joint)[0];
  loss.bone = download(ctx_, m.loss_bone)[0];
  loss.motion = download(ctx_, m.loss_motion)[0];
  return loss;
}

std::array<Tensor, 3> Autoencoder::loss_terms() const {
  return {impl_->loss_joint, impl_->loss_bone, impl_->loss_motion};
}

void Autoencoder::forward_enqueue(const Tensor& x, const std::vector<int>& lengths, bool train,
                                  uint64_t dropout_seed) {
  const Tensor z = encode_forward(x, lengths, train, dropout_seed);
  const Tensor y = decode_forward(z, train, dropout_seed);
  Impl& m = *impl_;
  ops::streams_forward(ctx_, m.A("y.bone"), m.A("y.motion"), y, m.lengths, m.bone_ref);
  const int64_t rows = int64_t{batch_} * frames_, F = config_.dims();
  auto rows_of = [&](const Tensor& t) { return t.reshaped({rows, F}); };
  const auto kind = config_.loss_kind();
  ops::regression_loss_forward(ctx_, kind, m.loss_joint, rows_of(y), rows_of(x), m.mask_joint, kSmoothL1Beta);
  ops::regression_loss_forward(ctx_, kind, m.loss_bone, rows_of(m.A("y.bone")), rows_of(m.A("bone")),
                               m.mask_joint, kSmoothL1Beta);
  ops::regression_loss_forward(ctx_, kind, m.loss_motion, rows_of(m.A("y.motion")), rows_of(m.A("motion")),
                               m.mask_motion, kSmoothL1Beta);
}

void Autoencoder::backward() {
  Impl& m = *impl_;
  require(batch_ > 0 && !m.x.empty(), "autoencoder: backward() needs a forward() first");
  const int64_t rows = int64_t{batch_} * frames_, F = config_.dims();
  auto rows_of = [&](const Tensor& t) { return t.reshaped({rows, F}); };
  const auto kind = config_.loss_kind();
  ops::regression_loss_backward(ctx_, kind, rows_of(m.G("y")), rows_of(m.A("y")), rows_of(m.x),
                                m.mask_joint, kSmoothL1Beta, 1.0f);
  ops::regression_loss_backward(ctx_, kind, rows_of(m.G("y.bone")), rows_of(m.A("y.bone")),
                                rows_of(m.A("bone")), m.mask_joint, kSmoothL1Beta, 1.0f);
  ops::regression_loss_backward(ctx_, kind, rows_of(m.G("y.motion")), rows_of(m.A("y.motion")),
                                rows_of(m.A("motion")), m.mask_motion, kSmoothL1Beta, 1.0f);
  ops::streams_backward(ctx_, m.G("y"), m.G("y.bone"), m.G("y.motion"), m.lengths, m.bone_ref);
  encode_backward(decode_backward(m.G("y")));
}

}  // namespace coamd::models
