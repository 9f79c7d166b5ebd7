#include "models/autoencoder.h"

#include <random>

#include "op_test.h"
#include "ref/autoencoder.h"

namespace coamd::test {
namespace {

using models::AeConfig;
using models::Autoencoder;

AeConfig micro_config() {
  AeConfig c;
  c.width = 8;
  c.latent = 8;
  return c;
}

std::map<std::string, ref::Vec> download_params(const Autoencoder& ae) {
  std::map<std::string, ref::Vec> out;
  for (size_t i = 0; i < ae.params().entries().size(); ++i) {
    const std::vector<float> v = download(ctx(), ae.params().param(i));
    out[ae.params().entries()[i].name] = Eigen::Map<const Eigen::VectorXf>(v.data(), v.size()).cast<double>();
  }
  return out;
}

// Normalised-looking poses, zero on padding frames.
ref::Vec random_poses(int batch, int frames, const std::vector<int>& lengths, uint64_t seed) {
  ref::Vec x = random_vec(int64_t{batch} * frames * 66, seed, -2.0, 2.0);
  for (int b = 0; b < batch; ++b)
    for (int t = lengths[b]; t < frames; ++t) x.segment((int64_t{b} * frames + t) * 66, 66).setZero();
  return x;
}

TEST(Autoencoder, PaperPresetHas19_04MParameters) {
  // From the architecture (model-spec §2): encoder 9,488,384 + decoder 9,546,818.
  int64_t encoder = 0, total = 0;
  for (const auto& c : models::ae_convs(AeConfig::preset("paper"))) {
    const int64_t n = int64_t{c.channels_out} * c.kernel * c.channels_in + c.channels_out;
    total += n;
    if (c.name.rfind("enc.", 0) == 0) encoder += n;
  }
  EXPECT_EQ(encoder, 9488384);
  EXPECT_EQ(total, 19035202);
  const Autoencoder ae(ctx(), AeConfig::preset("paper"), 1);
  EXPECT_EQ(ae.params().parameter_count(), 19035202);
  EXPECT_EQ(models::ae_dilations(ae.config()), (std::vector<int>{9, 3, 1}));
}

TEST(Autoencoder, ConfigRoundTripsThroughJsonAndPresetsAreChecked) {
  AeConfig c = AeConfig::preset("small");
  c.dropout = 0.1f;
  const AeConfig d = AeConfig::from_json(c.to_json());
  EXPECT_EQ(d.width, 256);
  EXPECT_EQ(d.latent, 256);
  EXPECT_FLOAT_EQ(d.dropout, 0.1f);
  EXPECT_EQ(d.skeleton, "smpl22");
  EXPECT_THROW(AeConfig::preset("huge"), Error);
  EXPECT_THROW(AeConfig::from_json("{width"), Error);
}

TEST(Autoencoder, InitIsDeterministicAndWithinPyTorchBounds) {
  const Autoencoder a(ctx(), micro_config(), 7), b(ctx(), micro_config(), 7), c(ctx(), micro_config(), 8);
  const auto pa = download_params(a), pb = download_params(b), pc = download_params(c);
  for (const auto& conv : models::ae_convs(micro_config())) {
    const double bound = 1.0 / std::sqrt(double(conv.channels_in * conv.kernel));
    for (const char* part : {".weight", ".bias"}) {
      const std::string n = conv.name + part;
      EXPECT_EQ(pa.at(n), pb.at(n)) << n;
      EXPECT_NE(pa.at(n), pc.at(n)) << n;
      EXPECT_LE(pa.at(n).cwiseAbs().maxCoeff(), bound) << n;
      if (pa.at(n).size() >= 64)  // not a degenerate init (a miss has odds 2^-64)
        EXPECT_GT(pa.at(n).cwiseAbs().maxCoeff(), 0.5 * bound) << n;
    }
  }
}

// The device network (forward, loss, backward) against the double reference, every gradient.
TEST(Autoencoder, ForwardAndEveryGradientMatchTheReference) {
  AeConfig config = micro_config();
  for (int frames : {8, 12}) {
    for (bool train : {true, false}) {
      const uint64_t seed = fresh_seed();
      config.loss = train ? "l1" : "smooth_l1";  // both loss kinds, each path once
      SCOPED_TRACE("frames=" + std::to_string(frames) + " train=" + std::to_string(train) +
                   " loss=" + config.loss + " seed=" + std::to_string(seed));
      const int batch = 2;
      const std::vector<int> lengths = {frames, frames - 3};
      Autoencoder ae(ctx(), config, seed);
      const ref::Vec x = random_poses(batch, frames, lengths, seed + 1);
      Guarded gx({batch, frames, 66}, "x");
      gx.set(x);
      const models::AeLoss loss = ae.forward(gx, lengths, train, seed + 2);
      const ref::Vec y = Eigen::Map<const Eigen::VectorXf>(download(ctx(), ae.decode_forward(
          ae.encode_forward(gx, lengths, train, seed + 2), train, seed + 2)).data(), int64_t{batch} * frames * 66).cast<double>();
      ae.forward(gx, lengths, train, seed + 2);
      ae.backward();
      const auto params = download_params(ae);
      const ref::AeResult want =
          ref::autoencoder_forward_backward(config, params, x, lengths, batch, frames, train, seed + 2);
      expect_nmse(y, want.y, 1e-10, "decoded joints");
      EXPECT_NEAR(loss.joint, want.loss_joint, 1e-5 * want.loss_joint);
      EXPECT_NEAR(loss.bone, want.loss_bone, 1e-5 * want.loss_bone);
      EXPECT_NEAR(loss.motion, want.loss_motion, 1e-5 * want.loss_motion);
      for (size_t i = 0; i < ae.params().entries().size(); ++i) {
        const std::string& name = ae.params().entries()[i].name;
        const std::vector<float> g = download(ctx(), ae.params().grad(i));
        expect_nmse(Eigen::Map<const Eigen::VectorXf>(g.data(), g.size()).cast<double>(),
                    want.grads.at(name), 1e-8, "gradient of " + name);
      }
      EXPECT_GT(gx.get().size(), 0);  // guard regions of the input intact
    }
  }
}

// The reference's gradient against central differences on a few parameters of every kind.
TEST(Autoencoder, ReferenceGradientMatchesFiniteDifferences) {
  AeConfig config = micro_config();
  config.loss = "smooth_l1";  // smooth everywhere, so central differences see no L1 kink
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int batch = 2, frames = 8;
  const std::vector<int> lengths = {8, 6};
  const Autoencoder ae(ctx(), config, seed);
  std::map<std::string, ref::Vec> params = download_params(ae);
  const ref::Vec x = random_poses(batch, frames, lengths, seed + 1);
  const ref::AeResult base =
      ref::autoencoder_forward_backward(config, params, x, lengths, batch, frames, true, seed + 2);
  for (const char* name : {"enc.stem.joint.weight", "enc.stem.bone.weight", "enc.stem.motion.bias",
                           "enc.down0.conv.weight", "enc.down1.res2.conv1.weight", "enc.out.bias",
                           "dec.in.weight", "dec.up1.res0.conv2.weight", "dec.up0.conv.bias",
                           "dec.out.weight", "dec.out.bias"}) {
    SCOPED_TRACE(name);
    const int64_t n = std::min<int64_t>(6, params.at(name).size());
    const ref::Vec original = params.at(name);
    auto f = [&](const ref::Vec& head) {
      params.at(name).head(n) = head;
      const double l = ref::autoencoder_forward_backward(config, params, x, lengths, batch, frames,
                                                         true, seed + 2, false).total();
      params.at(name) = original;
      return l;
    };
    expect_gradient(f, original.head(n), base.grads.at(name).head(n), 1e-5, name);
  }
}

// Batches wider than the arena's 64-element alignment, and re-sizing between passes.
TEST(Autoencoder, ArenasFitEveryBatchShape) {
  Autoencoder ae(ctx(), micro_config(), 2);
  for (const auto& [batch, frames] : std::vector<std::pair<int, int>>{{130, 4}, {3, 8}}) {
    SCOPED_TRACE("batch=" + std::to_string(batch) + " frames=" + std::to_string(frames));
    Guarded x({batch, frames, 66}, "x");
    x.set(random_vec(int64_t{batch} * frames * 66, fresh_seed()));
    const models::AeLoss loss = ae.forward(x, std::vector<int>(batch, frames), true, 1);
    EXPECT_TRUE(std::isfinite(loss.total()));
    ae.backward();
    EXPECT_EQ(ae.batch(), batch);
  }
}

TEST(Autoencoder, ShapeErrorsAreClear) {
  Autoencoder ae(ctx(), micro_config(), 1);
  Guarded bad({2, 10, 66}, "x10"), wide({2, 8, 65}, "x65");
  EXPECT_THROW(ae.forward(bad, {10, 10}, false, 0), Error);
  try {
    ae.forward(wide, {8, 8}, false, 0);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'x65'"), std::string::npos) << e.what();
  }
  Guarded x({2, 8, 66}, "x");
  EXPECT_THROW(ae.forward(x, {8, 9}, false, 0), Error);
  EXPECT_THROW(ae.forward(x, {8}, false, 0), Error);
}

}  // namespace
}  // namespace coamd::test
