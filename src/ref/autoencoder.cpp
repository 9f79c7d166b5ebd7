#include "ref/autoencoder.h"

#include "data/skeleton.h"
#include "ref/activation.h"
#include "ref/conv1d.h"
#include "ref/dropout.h"
#include "ref/loss.h"
#include "ref/streams.h"
#include "ref/upsample.h"

namespace coamd::ref {
namespace {

using ops::Activation;
constexpr int kDownBlocks = 2;

Vec relu(const Vec& v) { return activation_forward(Activation::relu, v); }
Vec relu_backward(const Vec& d, const Vec& in) { return activation_backward(Activation::relu, d, in); }
Vec upsample(const Vec& v, int64_t cols) {
  const Mat m = upsample2x_forward(Eigen::Map<const Mat>(v.data(), v.size() / cols, cols));
  return Eigen::Map<const Vec>(m.data(), m.size());
}
Vec upsample_backward(const Vec& d, int64_t cols) {
  const Mat m = upsample2x_backward(Eigen::Map<const Mat>(d.data(), d.size() / cols, cols));
  return Eigen::Map<const Vec>(m.data(), m.size());
}

struct ResActs {
  Vec in, a, c1, r;
};

// Forward keeps what backward needs; backward mirrors models::Autoencoder's passes.
class Network {
 public:
  Network(const models::AeConfig& c, const std::map<std::string, Vec>& params, int batch,
          int frames, float dropout, uint64_t seed)
      : c_(c), params_(params), batch_(batch), frames_(frames), dropout_(dropout), seed_(seed) {
    for (const auto& conv : models::ae_convs(c)) convs_.emplace(conv.name, conv);
  }

  Vec conv(const std::string& name, const Vec& in) const {
    return conv1d_forward(shape(name), in, params_.at(name + ".weight"), params_.at(name + ".bias"));
  }
  // Returns d_in; accumulates the parameter gradients.
  Vec conv_backward(const std::string& name, const Vec& d_out, const Vec& in) {
    Conv1dGrads g = conv1d_backward(shape(name), d_out, in, params_.at(name + ".weight"));
    accumulate(name + ".weight", g.d_weight);
    accumulate(name + ".bias", g.d_bias);
    return g.d_in;
  }

  Vec resnet(const std::string& prefix, Vec h, int first_block, std::vector<ResActs>& acts) const {
    for (int k = 0; k < c_.depth; ++k) {
      const std::string p = prefix + ".res" + std::to_string(k);
      ResActs s;
      s.in = h;
      s.a = relu(h);
      s.c1 = conv(p + ".conv1", s.a);
      s.r = relu(s.c1);
      h = h + dropout_forward(conv(p + ".conv2", s.r), dropout_, seed_, models::ae_dropout_offset(first_block + k));
      acts.push_back(std::move(s));
    }
    return h;
  }
  Vec resnet_backward(const std::string& prefix, Vec d, int first_block, const std::vector<ResActs>& acts) {
    for (int k = c_.depth - 1; k >= 0; --k) {
      const std::string p = prefix + ".res" + std::to_string(k);
      const ResActs& s = acts[k];
      const Vec d_c2 = dropout_backward(d, dropout_, seed_, models::ae_dropout_offset(first_block + k));
      const Vec d_c1 = relu_backward(conv_backward(p + ".conv2", d_c2, s.r), s.c1);
      d = d + relu_backward(conv_backward(p + ".conv1", d_c1, s.a), s.in);
    }
    return d;
  }

  std::map<std::string, Vec> grads;

 private:
  ops::Conv1dShape shape(const std::string& name) const { return convs_.at(name).shape(batch_, frames_); }
  void accumulate(const std::string& name, const Vec& g) {
    Vec& dst = grads[name];
    if (dst.size() == 0) dst = Vec::Zero(g.size());
    dst += g;
  }

  const models::AeConfig& c_;
  const std::map<std::string, Vec>& params_;
  std::map<std::string, models::AeConv> convs_;
  int batch_, frames_;
  float dropout_;
  uint64_t seed_;
};

}  // namespace

AeResult autoencoder_forward_backward(const models::AeConfig& c,
                                      const std::map<std::string, Vec>& params, const Vec& x,
                                      const std::vector<int>& lengths, int batch, int frames,
                                      bool train, uint64_t seed, bool with_grads) {
  const auto& bone_ref = data::skeleton_by_name(c.skeleton).bone_ref;
  const int64_t F = c.dims(), W = c.width, rows = int64_t{batch} * frames;
  Network net(c, params, batch, frames, train ? c.dropout : 0.0f, seed);

  // Encoder.
  const StreamsRef in = streams_forward(x, lengths, bone_ref, batch, frames);
  const Vec fused = (net.conv("enc.stem.joint", x) + net.conv("enc.stem.bone", in.bone) +
                     net.conv("enc.stem.motion", in.motion)) / 3.0;
  std::vector<Vec> down_in(kDownBlocks), down_conv(kDownBlocks);
  std::vector<std::vector<ResActs>> enc_res(kDownBlocks), dec_res(kDownBlocks);
  Vec h = relu(fused);
  for (int i = 0; i < kDownBlocks; ++i) {
    const std::string b = "enc.down" + std::to_string(i);
    down_in[i] = h;
    down_conv[i] = net.conv(b + ".conv", h);
    h = net.resnet(b, down_conv[i], i * c.depth, enc_res[i]);
  }
  const Vec enc_last = h;
  AeResult result;
  result.z = net.conv("enc.out", h);

  // Decoder.
  const Vec dec_in = net.conv("dec.in", result.z);
  h = relu(dec_in);
  std::vector<Vec> up_in(kDownBlocks), up(kDownBlocks);
  for (int i = 0; i < kDownBlocks; ++i) {
    const std::string b = "dec.up" + std::to_string(i);
    up_in[i] = h;
    up[i] = upsample(net.resnet(b, h, (kDownBlocks + i) * c.depth, dec_res[i]), W);
    h = net.conv(b + ".conv", up[i]);
  }
  const Vec top = h;
  const Vec mid = net.conv("dec.mid", h);
  const Vec mid_relu = relu(mid);
  result.y = net.conv("dec.out", mid_relu);

  // Loss: L1 or SmoothL1 (config) on the joints and on the bones and motion re-derived from them.
  const StreamsRef out = streams_forward(result.y, lengths, bone_ref, batch, frames);
  Vec mask_joint = Vec::Zero(rows), mask_motion = Vec::Zero(rows);
  for (int b = 0; b < batch; ++b)
    for (int t = 0; t < lengths[b]; ++t) {
      mask_joint[int64_t{b} * frames + t] = 1;
      mask_motion[int64_t{b} * frames + t] = t > 0;
    }
  auto mat = [&](const Vec& v) { return Mat(Eigen::Map<const Mat>(v.data(), rows, F)); };
  const auto kind = c.loss_kind();
  result.loss_joint = regression_loss_forward(kind, mat(result.y), mat(x), mask_joint, 1.0);
  result.loss_bone = regression_loss_forward(kind, mat(out.bone), mat(in.bone), mask_joint, 1.0);
  result.loss_motion = regression_loss_forward(kind, mat(out.motion), mat(in.motion), mask_motion, 1.0);
  if (!with_grads) return result;

  auto vec = [](const Mat& m) { return Vec(Eigen::Map<const Vec>(m.data(), m.size())); };
  const Vec d_bone = vec(regression_loss_backward(kind, mat(out.bone), mat(in.bone), mask_joint, 1.0, 1.0));
  const Vec d_motion = vec(regression_loss_backward(kind, mat(out.motion), mat(in.motion), mask_motion, 1.0, 1.0));
  Vec d = vec(regression_loss_backward(kind, mat(result.y), mat(x), mask_joint, 1.0, 1.0)) +
          streams_backward(d_bone, d_motion, lengths, bone_ref, batch, frames);

  // Decoder backward.
  d = relu_backward(net.conv_backward("dec.out", d, mid_relu), mid);
  d = net.conv_backward("dec.mid", d, top);
  for (int i = kDownBlocks - 1; i >= 0; --i) {
    const std::string b = "dec.up" + std::to_string(i);
    d = upsample_backward(net.conv_backward(b + ".conv", d, up[i]), W);
    d = net.resnet_backward(b, d, (kDownBlocks + i) * c.depth, dec_res[i]);
  }
  d = net.conv_backward("dec.in", relu_backward(d, dec_in), result.z);

  // Encoder backward (the streams are data; the stems need parameter gradients only).
  d = net.conv_backward("enc.out", d, enc_last);
  for (int i = kDownBlocks - 1; i >= 0; --i) {
    const std::string b = "enc.down" + std::to_string(i);
    d = net.resnet_backward(b, d, i * c.depth, enc_res[i]);
    d = net.conv_backward(b + ".conv", d, down_in[i]);
  }
  d = relu_backward(d, fused) / 3.0;
  net.conv_backward("enc.stem.joint", d, x);
  net.conv_backward("enc.stem.bone", d, in.bone);
  net.conv_backward("enc.stem.motion", d, in.motion);
  result.grads = std::move(net.grads);
  return result;
}

}  // namespace coamd::ref
