// The packed-parameter cache of the CPU GEMM (gemm_cpu.h): a ParamStore weight is packed once and
// reused bit for bit while it is unchanged; every way of writing parameters (AdamW, uploads as a
// checkpoint load does them, copies, fills, copies of the store) makes the next GEMM use the new
// values; sub-tensors of one flat buffer never share a packing; ordinary tensors are never cached.
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "blas/gemm.h"
#include "blas/gemm_cpu.h"
#include "op_test.h"
#include "train/optimizer.h"

namespace coamd::test {
namespace {

// Float accumulation over K <= 600 against a double reference (the bound of tests/ops/test_gemm).
constexpr double kBound = 1e-11;

// How the weight W enters the product. b_nt: C (m x n) = X W^T, W [n, k] is op(B), packed
// (a linear layer's forward). a_nn: C = W X, W [m, k] is op(A), packed because it
// is large and re-read by more than 4 column panels.
enum class Side { b_nt, a_nn };
struct Use {
  Side side;
  int m, n, k;
};
constexpr Use kUses[] = {{Side::b_nt, 49, 100, 70}, {Side::a_nn, 300, 160, 260}};

std::string describe(const Use& u) {
  return std::string(u.side == Side::b_nt ? "W as op(B), NT" : "W as op(A), NN") +
         " m=" + std::to_string(u.m) + " n=" + std::to_string(u.n) + " k=" + std::to_string(u.k);
}

Shape weight_shape(const Use& u) { return {u.side == Side::b_nt ? u.n : u.m, u.k}; }
Shape other_shape(const Use& u) { return u.side == Side::b_nt ? Shape{u.m, u.k} : Shape{u.k, u.n}; }

std::vector<float> to_float(const ref::Mat& m) {
  return std::vector<float>(m.data(), m.data() + m.size());
}

ref::Mat host(const Tensor& t) {
  const std::vector<float> v = download(ctx(), t);
  ref::Mat m(t.dim(0), t.dim(1));
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = v[static_cast<size_t>(i)];
  return m;
}

void set_random(const Tensor& t, uint64_t seed) {
  upload(ctx(), t, to_float(random_mat(t.dim(0), t.dim(1), seed)));
}

// C = the product of W and X on the packed backend, checked against the double reference of the
// values W and X hold now; returns C's bits.
std::vector<float> multiply(const Use& u, const Tensor& w, const Tensor& x) {
  Guarded c({u.m, u.n}, "c");
  if (u.side == Side::b_nt)
    gemm_on(GemmBackend::packed, ctx(), dense_gemm(Trans::no, Trans::yes, u.m, u.n, u.k), 1.0f, x,
            w, 0.0f, c);
  else
    gemm_on(GemmBackend::packed, ctx(), dense_gemm(Trans::no, Trans::no, u.m, u.n, u.k), 1.0f, w,
            x, 0.0f, c);
  const ref::Mat want = u.side == Side::b_nt ? ref::Mat(host(x) * host(w).transpose())
                                             : ref::Mat(host(w) * host(x));
  const ref::Mat got = c.get_mat(u.m, u.n);
  expect_nmse(got, want, kBound, "C = product with '" + w.name + "'");
  return to_float(got);
}

// Two weights of one shape in one flat buffer, at different offsets, with random values.
struct Weights {
  explicit Weights(const Use& u, uint64_t seed) {
    store.add("w0", weight_shape(u));
    store.add("w1", weight_shape(u));
    store.allocate(ctx());
    set_random(store.param(0), seed);
    set_random(store.param(1), seed + 1);
  }
  ParamStore store;
};

struct Delta {
  uint64_t packs, hits, launches;
};

// What `call` did to the cache counters and the launch count.
template <class F>
Delta measure(F call) {
  const gemm_cpu::PackCacheStats before = gemm_cpu::pack_cache_stats(ctx());
  const uint64_t launches = ctx().launch_count();
  call();
  const gemm_cpu::PackCacheStats after = gemm_cpu::pack_cache_stats(ctx());
  return {after.packs - before.packs, after.hits - before.hits, ctx().launch_count() - launches};
}

// Runs body(use, seed, weights, x) for every use, each with a fresh seed (in the trace), a store
// holding the weight and a random other operand x.
template <class F>
void for_each_use(F body) {
  for (const Use& u : kUses) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(describe(u) + " seed=" + std::to_string(seed));
    Weights w(u, seed);
    const Tensor x = make_tensor(ctx(), other_shape(u), "x");
    set_random(x, seed + 2);
    body(u, seed, w, x);
  }
}

TEST(GemmPackCache, RepeatedCallsPackTheWeightOnceAndGiveIdenticalBits) {
  for_each_use([&](const Use& u, uint64_t, Weights& w, const Tensor& x) {
    std::vector<float> first, second;
    const Delta miss = measure([&] { first = multiply(u, w.store.param(0), x); });
    const Delta hit = measure([&] { second = multiply(u, w.store.param(0), x); });
    EXPECT_EQ(miss.packs, 1u);
    EXPECT_EQ(hit.packs, 0u);
    EXPECT_EQ(hit.hits, 1u);
    EXPECT_EQ(hit.launches + 1, miss.launches) << "the second call must skip the pack launch";
    EXPECT_EQ(first, second) << "a cached packing must give the same bits";
    const Tensor plain = make_tensor(ctx(), weight_shape(u), "plain copy");
    copy(ctx(), plain, w.store.param(0));
    EXPECT_EQ(multiply(u, plain, x), first) << "the same bits as a weight packed per call";
  });
}

TEST(GemmPackCache, AdamWStepIsSeenByTheNextGemm) {
  for_each_use([&](const Use& u, uint64_t seed, Weights& w, const Tensor& x) {
    const std::vector<float> before = multiply(u, w.store.param(0), x);
    for (size_t i = 0; i < 2; ++i) set_random(w.store.grad(i), seed + 3 + i);
    train::AdamW adamw(ctx(), w.store, {});
    adamw.step(ctx(), 0.1f);
    std::vector<float> after;
    const Delta d = measure([&] { after = multiply(u, w.store.param(0), x); });
    EXPECT_EQ(d.packs, 1u);
    EXPECT_NE(before, after) << "the step must change the product";
  });
}

// Every host-side way of writing parameters, each followed by a product with the new values.
TEST(GemmPackCache, WritesOfEveryKindAreSeenByTheNextGemm) {
  const Use u = kUses[0];
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE(describe(u) + " seed=" + std::to_string(seed));
  Weights w(u, seed);
  const ParamStore& store = w.store;
  const Tensor x = make_tensor(ctx(), other_shape(u), "x");
  set_random(x, seed + 2);
  const Tensor source = make_tensor(ctx(), weight_shape(u), "source");
  const ParamStore::Entry& e = store.entries()[0];
  const std::vector<std::pair<std::string, std::function<void(uint64_t)>>> writes = {
      {"upload to the parameter", [&](uint64_t s) { set_random(store.param(0), s); }},
      {"upload to a view of the flat buffer (checkpoint load)",
       [&](uint64_t s) { set_random(store.flat_params().view(e.offset, e.shape, e.name), s); }},
      {"upload to the whole flat buffer",
       [&](uint64_t s) {
         ref::Vec all = random_vec(static_cast<int64_t>(store.size()), s);
         upload(ctx(), store.flat_params(), std::vector<float>(all.data(), all.data() + all.size()));
       }},
      {"staged upload", [&](uint64_t s) {
         StagedUpload<float> staged;
         staged(ctx(), store.param(0), to_float(random_mat(e.shape[0], e.shape[1], s)));
       }},
      {"device copy into the parameter",
       [&](uint64_t s) {
         set_random(source, s);
         copy(ctx(), store.param(0), source);
       }},
      {"fill", [&](uint64_t s) { fill(ctx(), store.param(0), 0.01f * static_cast<float>(s % 97)); }},
      {"upload through a copy of the store", [&](uint64_t s) {
         const ParamStore copy_of_store = store;
         set_random(copy_of_store.param(0), s);
       }}};
  std::vector<float> last = multiply(u, store.param(0), x);
  uint64_t s = seed + 10;
  for (const auto& [what, write] : writes) {
    SCOPED_TRACE(what);
    write(++s);
    std::vector<float> now;
    const Delta d = measure([&] { now = multiply(u, store.param(0), x); });
    EXPECT_EQ(d.packs, 1u);
    EXPECT_NE(now, last);
    last = now;
  }
  // A write to the other entry leaves this one's packing valid.
  set_random(store.param(1), ++s);
  const Delta d = measure([&] { EXPECT_EQ(multiply(u, store.param(0), x), last); });
  EXPECT_EQ(d.hits, 1u);
}

TEST(GemmPackCache, SubTensorsOfOneBufferNeverShareAPacking) {
  for_each_use([&](const Use& u, uint64_t, Weights& w, const Tensor& x) {
    // Each product is checked against its own weight; the third and fourth come from the cache.
    const Delta d = measure([&] {
      const std::vector<float> c0 = multiply(u, w.store.param(0), x);
      const std::vector<float> c1 = multiply(u, w.store.param(1), x);
      EXPECT_NE(c0, c1);
      EXPECT_EQ(multiply(u, w.store.param(0), x), c0);
      EXPECT_EQ(multiply(u, w.store.param(1), x), c1);
    });
    EXPECT_EQ(d.packs, 2u);
    EXPECT_EQ(d.hits, 2u);
  });
}

TEST(GemmPackCache, OrdinaryTensorsAreNeverCached) {
  for (const Use& u : kUses) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(describe(u) + " seed=" + std::to_string(seed));
    const Tensor w = make_tensor(ctx(), weight_shape(u), "plain weight");
    const Tensor x = make_tensor(ctx(), other_shape(u), "x");
    set_random(x, seed + 2);
    const Delta d = measure([&] {
      for (uint64_t i = 0; i < 3; ++i) {
        set_random(w, seed + 3 + i);  // new contents in the same buffer
        multiply(u, w, x);
      }
    });
    EXPECT_EQ(d.packs, 0u);
    EXPECT_EQ(d.hits, 0u);
  }
}

// A fresh store may get a freed store's cl_mem handle; its versions never match the old entries.
// The packings of dead stores are dropped before the cache next grows.
TEST(GemmPackCache, ANewStoreNeverSeesAnOldStoresPacking) {
  const Use u = kUses[0];
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE(describe(u) + " seed=" + std::to_string(seed));
  const Tensor x = make_tensor(ctx(), other_shape(u), "x");
  set_random(x, seed + 2);
  for (uint64_t i = 0; i < 3; ++i) {
    Weights w(u, seed + 10 * i);
    multiply(u, w.store.param(0), x);
    EXPECT_EQ(gemm_cpu::pack_cache_stats(ctx()).entries, 1u) << "only the live store's packing";
  }
}

// A cache smaller than the weights in use (as `paper`'s 1.6 GB were beside the old 1 GiB default):
// a loop over them keeps the packings that fit and packs the rest in scratch (plain LRU evicted each
// just before its next use and hit nothing), and a weight used twice while another idled displaces
// the idle one. Every product stays right, a repacking gives the same bits, and the cache never
// holds more than its capacity. Evicting waits for the queue first (gemm_cpu.cpp, admit), so no
// product here may read a packing freed under it.
TEST(GemmPackCache, ACacheSmallerThanTheWeightsKeepsWhatFitsAndStaysRight) {
  const Use u = kUses[0];
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE(describe(u) + " seed=" + std::to_string(seed));
  struct RestoreCapacity {
    ~RestoreCapacity() { gemm_cpu::set_pack_cache_capacity(gemm_cpu::kAutoPackCacheCapacity); }
  } restore;
  ParamStore store;
  for (int i = 0; i < 3; ++i) store.add("w" + std::to_string(i), weight_shape(u));
  store.allocate(ctx());
  for (size_t i = 0; i < 3; ++i) set_random(store.param(i), seed + i);
  const Tensor x = make_tensor(ctx(), other_shape(u), "x");
  set_random(x, seed + 5);

  // One packing's bytes: the growth from the first weight's to the second's (the first miss
  // dropped any dead store's packings left by earlier tests).
  std::vector<std::vector<float>> first(3);
  first[0] = multiply(u, store.param(0), x);
  const size_t one_weight = gemm_cpu::pack_cache_stats(ctx()).bytes;
  first[1] = multiply(u, store.param(1), x);
  const size_t packing = gemm_cpu::pack_cache_stats(ctx()).bytes - one_weight;
  ASSERT_GT(packing, 0u);

  // Room for two of the three.
  gemm_cpu::set_pack_cache_capacity(2 * packing + packing / 2);
  ASSERT_EQ(gemm_cpu::pack_cache_capacity(ctx()), 2 * packing + packing / 2);
  // What the products of the weights `order` did to the counters: packs, hits, declined.
  const auto run = [&](const std::vector<size_t>& order, bool bounded = true) {
    const gemm_cpu::PackCacheStats before = gemm_cpu::pack_cache_stats(ctx());
    for (const size_t i : order) {
      const std::vector<float> c = multiply(u, store.param(i), x);
      if (first[i].empty()) first[i] = c;
      EXPECT_EQ(c, first[i]) << "w" << i;
      if (bounded) EXPECT_LE(gemm_cpu::pack_cache_stats(ctx()).bytes, gemm_cpu::pack_cache_capacity(ctx()));
    }
    const gemm_cpu::PackCacheStats after = gemm_cpu::pack_cache_stats(ctx());
    return std::vector<uint64_t>{after.packs - before.packs, after.hits - before.hits,
                                 after.declined - before.declined};
  };
  using Counts = std::vector<uint64_t>;
  // A loop over the three: w0 and w1 stay and hit, w2 is packed in scratch each time.
  EXPECT_EQ(run({2, 0, 1, 2, 0, 1, 2}), (Counts{0, 4, 3}));
  // w2 again, with w0 and w1 idle since its last use: it displaces w0 (the colder), and hits next.
  EXPECT_EQ(run({2, 2}), (Counts{1, 1, 0}));
  EXPECT_EQ(gemm_cpu::pack_cache_stats(ctx()).entries, 2u);
  // w0 is now the newcomer: declined while w1 and w2 were used since, admitted when not.
  EXPECT_EQ(run({0, 1, 2, 0}), (Counts{0, 2, 2}));
  EXPECT_EQ(run({0}), (Counts{1, 0, 0}));

  // A capacity below one packing: nothing enters the cache (what it holds stays until displaced),
  // and products are still right.
  gemm_cpu::set_pack_cache_capacity(packing / 2);
  EXPECT_EQ(run({0, 1, 2}, false), (Counts{0, 0, 0}));
}

// Few rows times a parameter weight, as generation multiplies: x W^T (a linear layer) and x W, at
// m through the 8-row tile edges (and the 4-row half of the last panel; 49 and 98 are a motion's
// tokens without and with guidance) and n, k through the 32- and 16-wide vector edges, against the
// double reference. These take the direct product over W (not C^T = W x^T, whose 32-column tiles
// would hold m useful columns); x W^T packs W once and then reuses it. n = 520, k = 600 run the
// grouped tiles (up to 8 row panels per work-item) over three depth blocks, the last one partial.
// C starts as NaN (beta = 0, with a bias) or random values (beta = 0.5), and the guards around it
// must stay intact.
TEST(GemmPackCache, FewRowsTimesAWeightMatchTheReferenceAtTileEdges) {
  const Trans N = Trans::no, T = Trans::yes;
  const int nk[][2] = {{33, 17}, {31, 70}, {100, 16}, {520, 600}};
  for (const int m : {1, 2, 7, 8, 9, 15, 16, 17, 31, 32, 33, 48, 49, 50, 63, 64, 65, 97, 98, 99})
    for (const auto& [n, k] : nk)
      for (const Trans tb : {T, N}) {
        const bool bias = m % 2 == 1;
        const uint64_t seed = fresh_seed();
        SCOPED_TRACE("m=" + std::to_string(m) + " n=" + std::to_string(n) + " k=" +
                     std::to_string(k) + (tb == T ? " x W^T" : " x W") +
                     (bias ? " bias" : " beta=0.5") + " seed=" + std::to_string(seed));
        ParamStore store;
        store.add("W", tb == T ? Shape{n, k} : Shape{k, n});
        store.allocate(ctx());
        const Tensor w = store.param(0);
        set_random(w, seed);
        Guarded x({m, k}, "x"), c({m, n}, "C"), b({n}, "bias");
        const ref::Mat xv = random_mat(m, k, seed + 1);
        const ref::Mat c0 = bias ? ref::Mat(ref::Mat::Constant(m, n, std::nan("")))
                                 : random_mat(m, n, seed + 2);
        const ref::Vec bv = random_vec(n, seed + 3);
        x.set(xv);
        b.set(bv);
        const float beta = bias ? 0.0f : 0.5f;
        const ref::Mat wv = host(w);
        ref::Mat want = 0.75 * xv * (tb == T ? ref::Mat(wv.transpose()) : wv);
        if (bias) want.rowwise() += bv.transpose();
        else want += 0.5 * c0;
        for (int call = 0; call < 2; ++call) {
          c.set(c0);
          const Delta d = measure([&] {
            gemm_on(GemmBackend::packed, ctx(), dense_gemm(N, tb, m, n, k), 0.75f, x, w, beta, c,
                    bias ? b.tensor() : Tensor());
          });
          expect_nmse(c.get_mat(m, n), want, kBound, call == 0 ? "C, first call" : "C, again");
          if (tb == T) {
            EXPECT_EQ(d.packs, call == 0 ? 1u : 0u) << "W is packed on the first call only";
            EXPECT_EQ(d.hits, call == 0 ? 0u : 1u);
          }
        }
      }
}

TEST(GemmPackCache, VersionsBelongToParametersOnly) {
  ParamStore store;
  store.add("a", {3, 5});
  store.add("b", {4});
  store.allocate(ctx());
  const Tensor a = store.param("a");
  EXPECT_NE(param_version(a), 0u);
  EXPECT_EQ(param_version(store.grad("a")), 0u);
  EXPECT_EQ(param_version(store.flat_grads()), 0u);
  EXPECT_EQ(param_version(make_tensor(ctx(), {4}, "plain")), 0u);
  const uint64_t a0 = param_version(a), flat0 = param_version(store.flat_params());
  upload(ctx(), store.param("b"), std::vector<float>(4, 1.0f));
  EXPECT_EQ(param_version(a), a0) << "a write to b is not a write to a";
  EXPECT_NE(param_version(store.flat_params()), flat0) << "the flat view sees every write";
  fill(ctx(), store.flat_params().view(0, {2}, "head"), 0.0f);
  EXPECT_NE(param_version(a), a0) << "a write through the flat buffer may touch any entry";
  EXPECT_NE(param_version(a.slice(1, 1)), 0u) << "views keep the version";
}

}  // namespace
}  // namespace coamd::test
