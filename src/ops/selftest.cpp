#include "ops/selftest.h"

#include <chrono>
#include <functional>
#include <iomanip>
#include <random>
#include <string>
#include <vector>

#include "blas/gemm.h"
#include "ops/activation.h"
#include "ref/activation.h"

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
    out << "  " << std::left << std::setw(24) << c.op << std::setw(22) << c.shape << " NMSE "
        << std::scientific << std::setprecision(2) << e << " (bound " << c.bound << ") "
        << std::fixed << std::setprecision(1) << std::setw(8) << ms << " ms  "
        << (pass ? "ok" : "FAILED") << "\n";
  }
  out << (all ? "all ops agree with the CPU reference\n" : "SOME OPS FAILED\n");
  return all;
}

}  // namespace coamd::ops
