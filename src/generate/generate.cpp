#include "generate/generate.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include "data/files.h"
#include "eval/recognition.h"
#include "ops/embedding.h"
#include "ops/philox.h"
#include "runtime/error.h"

namespace coamd::generate {
namespace {

namespace philox = ops::philox;

// Philox sub-streams of one sample's seed.
enum SampleStream : uint64_t { kStreamOrder = 1, kStreamNoise = 2 };

int latent_channels(const Models& m) { return m.generator.config().transformer.channels; }

// Samples grouped by token length, so each group decodes at its own length with no padding.
std::map<int, std::vector<int>> by_length(const std::vector<int>& lengths) {
  std::map<int, std::vector<int>> groups;
  for (int b = 0; b < static_cast<int>(lengths.size()); ++b) groups[lengths[b]].push_back(b);
  return groups;
}

// Rows [l, D] of the samples of a group, gathered from latents [B, L, D].
std::vector<float> gather_group(const std::vector<float>& latents, const std::vector<int>& samples, int l,
                                int L, int D) {
  std::vector<float> out(size_t(samples.size()) * l * D);
  for (size_t i = 0; i < samples.size(); ++i) {
    const float* src = latents.data() + size_t(samples[i]) * L * D;
    std::copy(src, src + size_t(l) * D, out.begin() + i * size_t(l) * D);
  }
  return out;
}

bool same_stats(const data::NormStats& a, const data::NormStats& b) { return a.mean == b.mean && a.std == b.std; }

// The affine map from the AE's normalised space to the recognizer's: x_mar = x_ae a + c per
// dimension (identity when both checkpoints share their statistics).
struct Renormalize {
  std::vector<float> a, c;
  Renormalize(const data::NormStats& from, const data::NormStats& to) {
    a.resize(from.mean.size());
    c.resize(from.mean.size());
    for (size_t d = 0; d < a.size(); ++d) {
      a[d] = from.std[d] / to.std[d];
      c[d] = (from.mean[d] - to.mean[d]) / to.std[d];
    }
  }
};

void check_models(const Models& m) {
  const auto& t = m.generator.config().transformer;
  require(t.channels == m.ae.config().latent,
          "generate: the generator's tokens have " + std::to_string(t.channels) + " channels, the autoencoder's latents " +
              std::to_string(m.ae.config().latent));
  require(t.condition == m.mar.config().embed,
          "generate: the generator's text condition has " + std::to_string(t.condition) +
              " values, the recognizer's text embedding " + std::to_string(m.mar.config().embed));
  require(m.ae_stats.dims() == m.ae.config().dims() && m.mar_stats.dims() == m.mar.config().dims() &&
              m.ae.config().dims() == m.mar.config().dims(),
          "generate: the autoencoder and the recognizer must both see " + std::to_string(m.ae.config().dims()) +
              "-d motions with statistics of that size");
}

}  // namespace

models::GuidanceWeights guidance_weights_by_name(const std::string& streams) {
  if (streams == "jbm") return {};
  require(streams == "j" || streams == "jb" || streams == "jm",
          "guidance weights: '" + streams + "' is not jbm, j, jb or jm");
  models::GuidanceWeights weights{{0.0f, 0.0f, 0.0f, 0.0f}};
  for (char stream : streams)
    weights.w[stream == 'j' ? models::kJoint : stream == 'b' ? models::kBone : models::kMotion] = 1.0f / float(streams.size());
  return weights;
}

std::vector<int> cosine_schedule(int steps, int tokens) {
  require(steps >= 1 && tokens >= 1, "cosine_schedule: steps and tokens must be >= 1, got " + std::to_string(steps) +
                                         " and " + std::to_string(tokens));
  constexpr double kHalfPi = 1.57079632679489661923;
  std::vector<int> n(steps);
  for (int k = 0; k < steps; ++k) {
    const double tau = steps == 1 ? 0.0 : static_cast<double>(k) / (steps - 1);
    n[k] = std::max(1, static_cast<int>(std::lround(std::cos(kHalfPi * tau) * tokens)));
  }
  return n;
}

std::vector<float> text_embeddings(Context& ctx, models::Recognizer& mar, const std::vector<std::string>& texts) {
  return eval::embed_texts(ctx, mar, texts).values;
}

GuidanceGradient guidance_gradient(Context& ctx, const Models& m, const std::vector<float>& latents,
                                   const std::vector<int>& lengths, int L, const std::vector<float>& text,
                                   const models::GuidanceWeights& weights) {
  const int B = static_cast<int>(lengths.size()), D = latent_channels(m), E = m.mar.config().embed;
  const int dims = m.ae.config().dims();
  require(latents.size() == size_t(B) * L * D && text.size() == size_t(B) * E,
          "guidance_gradient: latents must be [B, L, D] and text [B, E]");
  const bool renormalize = !same_stats(m.ae_stats, m.mar_stats);
  const Renormalize map(m.ae_stats, m.mar_stats);
  GuidanceGradient out;
  out.score.assign(B, 0.0f);
  out.gradient.assign(latents.size(), 0.0f);
  for (const auto& [l, samples] : by_length(lengths)) {
    const int n = static_cast<int>(samples.size()), frames = 4 * l;
    const Tensor z = make_tensor(ctx, {n, l, D}, "guidance.z");
    upload(ctx, z, gather_group(latents, samples, l, L, D));
    Tensor x = m.ae.decode_forward(z, false, 0);
    if (renormalize) {
      std::vector<float> host = download(ctx, x);
      for (size_t i = 0; i < host.size(); ++i) host[i] = host[i] * map.a[i % dims] + map.c[i % dims];
      x = make_tensor(ctx, x.shape, "guidance.x_mar");
      upload(ctx, x, host);
    }
    std::vector<float> c(size_t(n) * E);
    for (int i = 0; i < n; ++i)
      std::copy_n(text.begin() + size_t(samples[i]) * E, E, c.begin() + size_t(i) * E);
    const Tensor c_dev = make_tensor(ctx, {n, E}, "guidance.text");
    upload(ctx, c_dev, c);
    const Tensor d_x = make_tensor(ctx, x.shape, "guidance.d_x");
    // The recognizer gets the true frame lengths (4 tokens each). The released code passes the
    // token lengths here, so its recognizer attends to the first quarter of the decoded motion only.
    const std::vector<float> s = m.mar.guidance(x, std::vector<int>(n, frames), c_dev, weights, d_x);
    Tensor d_y = d_x;
    if (renormalize) {
      std::vector<float> host = download(ctx, d_x);
      for (size_t i = 0; i < host.size(); ++i) host[i] *= map.a[i % dims];
      upload(ctx, d_x, host);
    }
    const std::vector<float> g = download(ctx, m.ae.decode_backward(d_y));
    for (int i = 0; i < n; ++i) {
      out.score[samples[i]] = s[i];
      std::copy_n(g.begin() + size_t(i) * l * D, size_t(l) * D, out.gradient.begin() + size_t(samples[i]) * L * D);
    }
  }
  return out;
}

std::vector<data::Motion> decode_motions(Context& ctx, const Models& m, const std::vector<float>& latents,
                                         const std::vector<int>& lengths, int L) {
  const int D = latent_channels(m), dims = m.ae.config().dims();
  std::vector<data::Motion> motions(lengths.size());
  for (const auto& [l, samples] : by_length(lengths)) {
    const int n = static_cast<int>(samples.size()), frames = 4 * l;
    const Tensor z = make_tensor(ctx, {n, l, D}, "decode.z");
    upload(ctx, z, gather_group(latents, samples, l, L, D));
    std::vector<float> x = download(ctx, m.ae.decode_forward(z, false, 0));
    data::denormalize(m.ae_stats, x.data(), int64_t(n) * frames);
    for (int i = 0; i < n; ++i) {
      data::Motion& motion = motions[samples[i]];
      motion.frames = frames;
      motion.joints = dims / 3;
      motion.xyz.assign(x.begin() + size_t(i) * frames * dims, x.begin() + size_t(i + 1) * frames * dims);
    }
  }
  return motions;
}

float cfg_scale(const GenerateOptions& options, const Models& models) {
  return std::isnan(options.flow.guidance_scale) ? models.cfg_scale : options.flow.guidance_scale;
}

std::vector<Sample> generate(Context& ctx, const Models& m, const std::vector<Request>& requests,
                             const GenerateOptions& options, int max_tokens) {
  GenerateOptions o = options;
  o.flow.guidance_scale = cfg_scale(options, m);
  require(std::isfinite(o.flow.guidance_scale), "generate: the CFG scale must be finite");
  check_models(m);
  require(!requests.empty(), "generate: no prompts");
  require(o.steps >= 1 && o.flow.steps >= 1, "generate: steps and ODE steps must be >= 1");
  const int B = static_cast<int>(requests.size()), D = latent_channels(m);
  const int W = m.generator.config().transformer.width;
  std::vector<int> lengths(B);
  std::vector<std::string> texts(B);
  for (int b = 0; b < B; ++b) {
    const Request& r = requests[b];
    const std::string which = "generate: prompt " + std::to_string(b + 1);
    require(r.text.find_first_not_of(" \t\r\n") != std::string::npos, which + " is empty");
    const size_t bad_byte = data::invalid_utf8_at(r.text);
    require(bad_byte == std::string::npos, which + " is not UTF-8 (byte " + std::to_string(bad_byte) + ")");
    require(r.tokens >= 1 && r.tokens <= max_tokens, which + ": " + std::to_string(r.tokens) + " tokens (" +
                                                         std::to_string(4 * r.tokens) + " frames) outside [1, " +
                                                         std::to_string(max_tokens) + "] tokens");
    require(r.latents.empty() || r.latents.size() == size_t(r.tokens) * D,
            which + ": given latents must be [" + std::to_string(r.tokens) + ", " + std::to_string(D) + "]");
    require(r.generate.empty() || (r.generate.size() == size_t(r.tokens) && !r.latents.empty()),
            which + ": an edit mask needs one flag per token and the given latents");
    lengths[b] = r.tokens;
    texts[b] = r.text;
  }
  const int L = *std::max_element(lengths.begin(), lengths.end());

  // Tokens [B, L, D] on the host (padding zero), the order of each sample's open tokens and its
  // schedule over them.
  std::vector<float> tokens(size_t(B) * L * D, 0.0f);
  std::vector<std::vector<int>> order(B), schedule(B);
  std::vector<uint64_t> seeds(B);
  for (int b = 0; b < B; ++b) {
    const Request& r = requests[b];
    seeds[b] = philox::derive_seed(o.seed, b);
    if (!r.latents.empty()) std::copy(r.latents.begin(), r.latents.end(), tokens.begin() + size_t(b) * L * D);
    std::vector<float> score;
    for (int l = 0; l < r.tokens; ++l)
      if (r.generate.empty() || r.generate[l]) {
        order[b].push_back(l);
        score.push_back(philox::uniform(philox::stream_bits(philox::derive_seed(seeds[b], kStreamOrder), l)));
      }
    require(!order[b].empty(), "generate: prompt " + std::to_string(b + 1) + " has no token to generate");
    std::vector<int> rank(order[b].size());
    std::iota(rank.begin(), rank.end(), 0);
    std::stable_sort(rank.begin(), rank.end(), [&](int i, int j) { return score[i] < score[j]; });
    std::vector<int> sorted;
    for (int i : rank) sorted.push_back(order[b][i]);
    order[b] = std::move(sorted);
    schedule[b] = cosine_schedule(o.steps, static_cast<int>(order[b].size()));
  }
  const std::vector<float> text = text_embeddings(ctx, m.mar, texts);
  std::vector<Sample> out(B);

  // One guidance update of the tokens flagged in `update` [B, L].
  auto guide = [&](const std::vector<uint8_t>& update) {
    const GuidanceGradient g = guidance_gradient(ctx, m, tokens, lengths, L, text, o.weights);
    for (int b = 0; b < B; ++b) {
      out[b].scores.push_back(g.score[b]);
      const size_t first = size_t(b) * L * D, count = size_t(lengths[b]) * D;
      double norm2 = 0;
      for (size_t i = first; i < first + count; ++i) norm2 += double(g.gradient[i]) * g.gradient[i];
      const float step = o.gamma / static_cast<float>(std::sqrt(norm2) + 1e-8);
      for (int l = 0; l < lengths[b]; ++l)
        if (update[size_t(b) * L + l])
          for (int c = 0; c < D; ++c) tokens[first + size_t(l) * D + c] += step * g.gradient[first + size_t(l) * D + c];
    }
  };

  const bool cfg = o.flow.guidance_scale != 1.0f;  // s = 1 is the conditional velocity alone
  const Tensor tokens_dev = make_tensor(ctx, {B, L, D}, "generate.tokens");
  std::vector<uint8_t> generated(size_t(B) * L, 0);
  for (int k = 0; k < o.steps; ++k) {
    if (o.progress) o.progress(k, o.steps);
    std::vector<uint8_t> masked(size_t(B) * L, 0);
    std::vector<int32_t> cond_rows, uncond_rows;
    for (int b = 0; b < B; ++b)
      for (int i = 0; i < schedule[b][k]; ++i) {
        const int l = order[b][i];
        masked[size_t(b) * L + l] = 1;
        cond_rows.push_back(b * L + l);
        uncond_rows.push_back((B + b) * L + l);
      }
    upload(ctx, tokens_dev, tokens);
    const Tensor z = m.generator.condition_tokens(tokens_dev, masked, lengths, text, cfg);
    const Tensor table = z.reshaped({z.numel() / W, W});
    const int M = static_cast<int>(cond_rows.size());
    auto gather = [&](const std::vector<int32_t>& rows, const char* name) {
      const Tensor ids = make_tensor(ctx, {M}, std::string(name) + ".ids", DType::i32);
      upload(ctx, ids, rows);
      const Tensor picked = make_tensor(ctx, {M, W}, name);
      ops::embedding_forward(ctx, picked, table, ids, rows);
      return picked;
    };
    const Tensor z_cond = gather(cond_rows, "generate.z_cond");
    const Tensor z_uncond = cfg ? gather(uncond_rows, "generate.z_uncond") : Tensor{};
    // Each token's noise comes from its sample's stream, indexed by step and position, so a
    // sample's motion does not depend on the other prompts of the batch.
    std::vector<float> noise(size_t(M) * D);
    for (int r = 0; r < M; ++r) {
      const int b = cond_rows[r] / L, l = cond_rows[r] % L;
      const uint64_t stream = philox::derive_seed(philox::derive_seed(seeds[b], kStreamNoise), k);
      for (int c = 0; c < D; ++c) noise[size_t(r) * D + c] = static_cast<float>(philox::normal(stream, uint64_t(l) * D + c));
    }
    const Tensor noise_dev = make_tensor(ctx, {M, D}, "generate.noise");
    upload(ctx, noise_dev, noise);
    const std::vector<float> x = download(ctx, m.generator.sample_flow(z_cond, z_uncond, noise_dev, o.flow));
    for (int r = 0; r < M; ++r) {
      std::copy_n(x.begin() + size_t(r) * D, D, tokens.begin() + size_t(cond_rows[r]) * D);
      generated[cond_rows[r]] = 1;
    }
    if (o.guidance && !o.guidance_at_end) guide(masked);
  }
  if (o.guidance && o.guidance_at_end) guide(generated);

  const std::vector<data::Motion> motions = decode_motions(ctx, m, tokens, lengths, L);
  for (int b = 0; b < B; ++b) {
    out[b].latents.assign(tokens.begin() + size_t(b) * L * D, tokens.begin() + (size_t(b) * L + lengths[b]) * D);
    out[b].motion = motions[b];
    if (o.cleanup) out[b].cleanup = clean_motion(out[b].motion, data::smpl22().fps);
  }
  return out;
}

}  // namespace coamd::generate
