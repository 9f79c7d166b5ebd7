#include "ops/selftest.h"

#include <chrono>
#include <functional>
#include <iomanip>
#include <random>
#include <string>
#include <vector>

#include "blas/gemm.h"
#include "ops/activation.h"
#include "ops/conv1d.h"
#include "ops/dropout.h"
#include "ops/gru.h"
#include "ops/layernorm.h"
#include "ops/linear.h"
#include "ops/softmax.h"
#include "ref/activation.h"
#include "ref/conv1d.h"
#include "ref/dropout.h"
#include "ref/gru.h"
#include "ref/layernorm.h"
#include "ref/linear.h"
#include "ref/softmax.h"

namespace coamd::ops {
namespace {

using ref::Mat;
using ref::Vec;

Vec random_vec(int64_t n, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> dist(-2.0, 2.0);
  Vec v(n);
  for (auto& x : v) x = static_cast<float>(dist(rng));
  return v;
}

Tensor to_device(Context& ctx, const Vec& v, const std::string& name) {
  Tensor t = make_tensor(ctx, {v.size()}, name);
  upload(ctx, t, std::vector<float>(v.data(), v.data() + v.size()));
  return t;
}

Tensor to_device(Context& ctx, const Mat& m, const std::string& name) {
  const Vec flat = Eigen::Map<const Vec>(m.data(), m.size());
  return to_device(ctx, flat, name).reshaped({m.rows(), m.cols()});
}

Vec flat(const Mat& m) { return Eigen::Map<const Vec>(m.data(), m.size()); }

Vec from_device(Context& ctx, const Tensor& t) {
  auto host = download(ctx, t);
  Vec v(host.size());
  for (size_t i = 0; i < host.size(); ++i) v[i] = host[i];
  return v;
}

double nmse(const Vec& got, const Vec& want) {
  for (double x : got)
    if (!std::isfinite(x)) return std::numeric_limits<double>::infinity();
  const double norm = want.squaredNorm();
  return (got - want).squaredNorm() / (norm > 0 ? norm : 1.0);
}

struct Check {
  std::string op;
  std::string shape;
  double bound;
  std::function<double()> run;  // returns the NMSE
};

}  // namespace

bool selftest(Context& ctx, std::ostream& out) {
  std::mt19937_64 rng(20260417);
  std::vector<Check> checks;

  const Activation activations[] = {Activation::relu, Activation::leaky_relu, Activation::gelu,
                                    Activation::silu};
  for (Activation a : activations) {
    checks.push_back({std::string(activation_name(a)) + "_forward", "[4097]", 1e-10, [&, a] {
                        const Vec x = random_vec(4097, rng);
                        Tensor in = to_device(ctx, x, "in"), y = make_tensor(ctx, {4097}, "out");
                        activation_forward(ctx, a, y, in);
                        return nmse(from_device(ctx, y), ref::activation_forward(a, x));
                      }});
    checks.push_back({std::string(activation_name(a)) + "_backward", "[4097]", 1e-10, [&, a] {
                        const Vec x = random_vec(4097, rng), g = random_vec(4097, rng);
                        Tensor in = to_device(ctx, x, "in"), d_out = to_device(ctx, g, "d_out");
                        Tensor d_in = make_tensor(ctx, {4097}, "d_in");
                        activation_backward(ctx, a, d_in, d_out, in);
                        return nmse(from_device(ctx, d_in), ref::activation_backward(a, g, x));
                      }});
  }
  checks.push_back({"gemm", "65x63x129 (A^T B)", 1e-10, [&] {
                      const int m = 65, n = 63, k = 129;
                      const Vec a = random_vec(k * m, rng), b = random_vec(k * n, rng);
                      Tensor ta = to_device(ctx, a, "A"), tb = to_device(ctx, b, "B");
                      Tensor tc = make_tensor(ctx, {m * n}, "C");
                      gemm(ctx, dense_gemm(Trans::yes, Trans::no, m, n, k), 1.0f, ta, tb, 0.0f, tc);
                      const Mat want = Eigen::Map<const Mat>(a.data(), k, m).transpose() *
                                       Eigen::Map<const Mat>(b.data(), k, n);
                      return nmse(from_device(ctx, tc), Eigen::Map<const Vec>(want.data(), want.size()));
                    }});

  checks.push_back({"linear_forward", "[65, 129] x [63, 129]^T", 1e-10, [&] {
                      const Vec x = random_vec(65 * 129, rng), w = random_vec(63 * 129, rng),
                                b = random_vec(63, rng);
                      const Mat xm = Eigen::Map<const Mat>(x.data(), 65, 129);
                      const Mat wm = Eigen::Map<const Mat>(w.data(), 63, 129);
                      Tensor y = make_tensor(ctx, {65, 63}, "out");
                      linear_forward(ctx, y, to_device(ctx, xm, "in"), to_device(ctx, wm, "weight"),
                                     to_device(ctx, b, "bias"));
                      return nmse(from_device(ctx, y), flat(ref::linear_forward(xm, wm, b)));
                    }});
  checks.push_back({"conv1d_forward", "[2, 17, 33] k4 s2 p1 -> 31", 1e-10, [&] {
                      const Conv1dShape s{2, 17, 33, 31, 4, 2, 1, 1};
                      const Vec x = random_vec(2 * 17 * 33, rng), w = random_vec(31 * 4 * 33, rng),
                                b = random_vec(31, rng);
                      Tensor in = to_device(ctx, x, "in").reshaped({2, 17, 33});
                      Tensor weight = to_device(ctx, w, "weight").reshaped({31, 4, 33});
                      Tensor y = make_tensor(ctx, {2, s.length_out(), 31}, "out");
                      Tensor ws = make_tensor(ctx, {static_cast<int64_t>(conv1d_workspace_size(s))}, "workspace");
                      conv1d_forward(ctx, s, y, in, weight, to_device(ctx, b, "bias"), ws);
                      return nmse(from_device(ctx, y), ref::conv1d_forward(s, x, w, b));
                    }});
  checks.push_back({"layernorm_forward", "[65, 129] affine", 1e-10, [&] {
                      const Vec x = random_vec(65 * 129, rng), w = random_vec(129, rng),
                                b = random_vec(129, rng);
                      const Mat xm = Eigen::Map<const Mat>(x.data(), 65, 129);
                      Tensor y = make_tensor(ctx, {65, 129}, "out");
                      Tensor mean = make_tensor(ctx, {65}, "mean"), rstd = make_tensor(ctx, {65}, "rstd");
                      layernorm_forward(ctx, y, mean, rstd, to_device(ctx, xm, "in"),
                                        to_device(ctx, w, "weight"), to_device(ctx, b, "bias"), 1e-6f);
                      return nmse(from_device(ctx, y), flat(ref::layernorm_forward(xm, w, b, 1e-6).out));
                    }});
  checks.push_back({"softmax_forward", "[65, 197]", 1e-10, [&] {
                      const Vec x = random_vec(65 * 197, rng);
                      const Mat xm = Eigen::Map<const Mat>(x.data(), 65, 197);
                      Tensor y = make_tensor(ctx, {65, 197}, "out");
                      softmax_forward(ctx, y, to_device(ctx, xm, "in"), 197);
                      return nmse(from_device(ctx, y), flat(ref::softmax_forward(xm)));
                    }});
  checks.push_back({"dropout_forward", "[4097] p=0.2", 1e-12, [&] {
                      const Vec x = random_vec(4097, rng);
                      Tensor y = make_tensor(ctx, {4097}, "out");
                      dropout_forward(ctx, y, to_device(ctx, x, "in"), 0.2f, 7, 3);
                      return nmse(from_device(ctx, y), ref::dropout_forward(x, 0.2f, 7, 3));
                    }});
  // One reverse GRU over a batch of three lengths (full, partial, one frame), forward and the
  // input gradient of its backward.
  auto gru_check = [&](bool backward) {
    const ops::GruShape s{3, 17, 33, 65, true};
    const std::vector<int> lengths = {17, 9, 1};
    const int frames = s.batch * s.length, H = s.hidden;
    const Mat x = Eigen::Map<const Mat>(random_vec(frames * s.input, rng).data(), frames, s.input);
    const Mat h = Eigen::Map<const Mat>(random_vec(s.batch * H, rng).data(), s.batch, H);
    const Mat w_ih = Eigen::Map<const Mat>(random_vec(3 * H * s.input, rng).data(), 3 * H, s.input) / 8;
    const Mat w_hh = Eigen::Map<const Mat>(random_vec(3 * H * H, rng).data(), 3 * H, H) / 8;
    const ref::GruParams p{w_ih, w_hh, random_vec(3 * H, rng) / 8, random_vec(3 * H, rng) / 8};
    const GruParams dp{to_device(ctx, p.weight_ih, "weight_ih"), to_device(ctx, p.weight_hh, "weight_hh"),
                       to_device(ctx, p.bias_ih, "bias_ih"), to_device(ctx, p.bias_hh, "bias_hh")};
    Tensor in = to_device(ctx, x, "in").reshaped({s.batch, s.length, s.input});
    Tensor h0 = to_device(ctx, h, "h0"), len = make_tensor(ctx, {s.batch}, "lengths", DType::i32);
    upload(ctx, len, std::vector<int32_t>(lengths.begin(), lengths.end()));
    Tensor y = make_tensor(ctx, {s.batch, s.length, H}, "out"), final = make_tensor(ctx, {s.batch, H}, "final");
    Tensor gates = make_tensor(ctx, {s.batch, s.length, 4 * H}, "gates");
    Tensor ws = make_tensor(ctx, {static_cast<int64_t>(gru_workspace_size(s))}, "workspace");
    gru_forward(ctx, s, y, final, gates, ws, in, len, h0, dp);
    if (!backward) return nmse(from_device(ctx, y), flat(ref::gru_forward(x, lengths, h, p, true).out));
    const Mat g = Eigen::Map<const Mat>(random_vec(frames * H, rng).data(), frames, H);
    Tensor d_in = make_tensor(ctx, in.shape, "d_in");
    gru_backward(ctx, s, d_in, Tensor(), GruParams{}, ws, to_device(ctx, g, "d_out").reshaped(y.shape),
                 Tensor(), in, len, h0, y, gates, dp);
    return nmse(from_device(ctx, d_in), flat(ref::gru_backward(g, Mat(), x, lengths, h, p, true).d_in));
  };
  checks.push_back({"gru_forward", "[3, 17, 33] -> 65, reverse", 1e-10, [&] { return gru_check(false); }});
  checks.push_back({"gru_backward", "[3, 17, 33] -> 65, d_in", 1e-9, [&] { return gru_check(true); }});

  out << "selftest on [" << ctx.info().index << "] " << ctx.info().name << " ("
      << ctx.info().platform << ")\n";
  bool all = true;
  for (const auto& c : checks) {
    const auto start = std::chrono::steady_clock::now();
    const double e = c.run();
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    const bool pass = e <= c.bound;
    all = all && pass;
    out << "  " << std::left << std::setw(24) << c.op << std::setw(30) << c.shape << " NMSE "
        << std::scientific << std::setprecision(2) << e << " (bound " << c.bound << ") "
        << std::fixed << std::setprecision(1) << std::setw(8) << ms << " ms  "
        << (pass ? "ok" : "FAILED") << "\n";
  }
  out << (all ? "all ops agree with the CPU reference\n" : "SOME OPS FAILED\n");
  return all;
}

}  // namespace coamd::ops
