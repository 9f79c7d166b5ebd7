#include <cstdlib>
#include <limits>

#include "blas/gemm.h"
#include "blas/gemm_cpu.h"
#include "op_test.h"

namespace coamd::test {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
// Float accumulation over K <= 600 against a double reference: NMSE stays below 1e-12.
constexpr double kBound = 1e-11;

ref::Mat op(const ref::Mat& x, Trans t) { return t == Trans::yes ? ref::Mat(x.transpose()) : x; }

std::string trans_name(Trans t) { return t == Trans::yes ? "T" : "N"; }

// A row-major rows x cols operand stored with row stride cols + pad, `offset` elements into its
// buffer. Padding and the leading elements hold NaN (operands) or markers (C) that must survive.
struct StridedOperand {
  StridedOperand(int rows, int cols, int pad, int offset, const std::string& name, double filler)
      : rows(rows),
        cols(cols),
        ld(cols + pad),
        offset(offset),
        storage({static_cast<int64_t>(offset) + int64_t{rows} * (cols + pad)}, name) {
    stored = ref::Vec::Constant(offset + int64_t{rows} * ld, filler);
  }
  // Writes `values` into the rows x cols window and uploads everything.
  void set(const ref::Mat& values) {
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) stored[offset + int64_t{r} * ld + c] = values(r, c);
    storage.set(stored);
  }
  Tensor view() const { return storage.tensor().view(offset, {rows, ld}, storage.tensor().name); }
  // The window, after checking that everything outside it is bit-for-bit what was uploaded.
  ref::Mat window() const {
    const ref::Vec got = storage.get();
    ref::Mat out(rows, cols);
    int64_t changed = 0;
    for (int64_t i = 0; i < got.size(); ++i) {
      const int64_t j = i - offset;
      if (j >= 0 && j % ld < cols) {
        out(j / ld, j % ld) = got[i];
      } else if (!(got[i] == stored[i] || (std::isnan(got[i]) && std::isnan(stored[i])))) {
        ++changed;
      }
    }
    EXPECT_EQ(changed, 0) << "elements outside the rows x cols window changed";
    return out;
  }
  int rows, cols, ld, offset;
  Guarded storage;
  ref::Vec stored;
};

struct Case {
  int m, n, k;
  Trans ta = Trans::no, tb = Trans::no;
  int pad = 0, offset = 0;  // extra row stride and buffer offset for every operand
  float alpha = 0.75f, beta = 0.5f;
  bool bias = false;  // add a bias row (needs beta = 0)
};

std::string describe(const Case& c, uint64_t seed) {
  return "m=" + std::to_string(c.m) + " n=" + std::to_string(c.n) + " k=" + std::to_string(c.k) +
         " " + trans_name(c.ta) + trans_name(c.tb) + " pad=" + std::to_string(c.pad) +
         " offset=" + std::to_string(c.offset) + " alpha=" + std::to_string(c.alpha) +
         " beta=" + std::to_string(c.beta) + (c.bias ? " bias" : "") +
         " seed=" + std::to_string(seed);
}

class GemmTest : public ::testing::TestWithParam<GemmBackend> {
 protected:
  // Runs one case on the backend under test; beta = 0 starts from a C full of NaN, which the
  // GEMM must ignore.
  void check(const Case& c) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE(describe(c, seed));
    const int a_rows = c.ta == Trans::no ? c.m : c.k, a_cols = c.ta == Trans::no ? c.k : c.m;
    const int b_rows = c.tb == Trans::no ? c.k : c.n, b_cols = c.tb == Trans::no ? c.n : c.k;
    StridedOperand a(a_rows, a_cols, c.pad, c.offset, "A", kNan);
    StridedOperand b(b_rows, b_cols, c.pad, c.offset, "B", kNan);
    StridedOperand out(c.m, c.n, c.pad, c.offset, "C", 12345.0);
    const ref::Mat av = random_mat(a_rows, a_cols, seed), bv = random_mat(b_rows, b_cols, seed + 1);
    const ref::Mat c0 = c.beta == 0.0f ? ref::Mat(ref::Mat::Constant(c.m, c.n, kNan))
                                       : random_mat(c.m, c.n, seed + 2);
    a.set(av);
    b.set(bv);
    out.set(c0);
    GemmShape s = dense_gemm(c.ta, c.tb, c.m, c.n, c.k);
    s.lda = a.ld;
    s.ldb = b.ld;
    s.ldc = out.ld;
    const ref::Vec bias = random_vec(c.n, seed + 3);
    Guarded gbias({c.n}, "bias");
    gbias.set(bias);
    gemm_on(GetParam(), ctx(), s, c.alpha, a.view(), b.view(), c.beta, out.view(),
            c.bias ? gbias.tensor() : Tensor());
    ref::Mat want = double{c.alpha} * op(av, c.ta) * op(bv, c.tb);
    if (c.beta != 0.0f) want += double{c.beta} * c0;
    if (c.bias) want.rowwise() += bias.transpose();
    expect_nmse(out.window(), want, kBound, "gemm");
  }
};

// Each dimension in turn runs through the tile edges (8-row and 32-column tiles, and the 4-row
// half of the last row panel) while the others stay at awkward sizes; the transposes rotate
// along. Then the rows again (generation's 49 and 98 among them) beside more columns than rows and
// a K of two depth blocks (256 + 44): the packed kernel's grouped tiles, several row panels per
// work-item with partial sums kept between the blocks, in groups of 1-8 panels (n = 200 makes
// groups smaller so that the launch has enough work-items, n = 520 allows 8), with bias and NaN
// in C or beta = 0.5 in turn.
TEST_P(GemmTest, MatchesReferenceAtEdgeSizes) {
  const std::vector<int> sizes = {1,  15, 16, 17, 31, 32, 33, 48,  49,  50,
                                  63, 64, 65, 97, 98, 99, 127, 129};
  const Trans t[4][2] = {{Trans::no, Trans::no},
                         {Trans::no, Trans::yes},
                         {Trans::yes, Trans::no},
                         {Trans::yes, Trans::yes}};
  int turn = 0;
  for (int dim = 0; dim < 3; ++dim)
    for (int size : sizes) {
      Case c{dim == 0 ? size : 33, dim == 1 ? size : 65, dim == 2 ? size : 17};
      c.ta = t[turn % 4][0];
      c.tb = t[turn % 4][1];
      ++turn;
      check(c);
    }
  for (int rows : sizes) {
    if (rows > 99) continue;
    Case c{rows, turn % 2 == 0 ? 200 : 520, 300, t[turn % 4][0], t[turn % 4][1]};
    c.bias = turn % 3 == 0;
    c.beta = c.bias ? 0.0f : 0.5f;
    ++turn;
    check(c);
  }
}

// m = 13 takes the packed kernel's C^T = B^T A^T path (few rows), m = 37 the direct one.
TEST_P(GemmTest, MatchesReferenceForEveryTransposeWithStridesAndOffsets) {
  for (int m : {37, 13})
    for (Trans ta : {Trans::no, Trans::yes})
      for (Trans tb : {Trans::no, Trans::yes}) {
        Case c{m, 70, 45, ta, tb};
        c.pad = 5;
        c.offset = 3;
        check(c);
      }
}

// The packed kernel's operand paths, each in a case of its own: the 8-row operand X packed (from
// either layout), read in place as vectors (padding rows past m holding NaN are read and must
// not leak) or gathered; the 32-column operand Y read in place or packed (also when its last panel
// would run past the tensor); the transposed product for few rows; K split into blocks when the
// streamed operand is larger than L2 (beta and the bias then apply once).
TEST_P(GemmTest, CoversEveryOperandPath) {
  const Trans N = Trans::no, T = Trans::yes;
  Case cases[] = {{129, 161, 520, N, T},  // X and Y packed
                  {129, 160, 520, T, N},  // X and Y packed from the other layout (Y is re-read)
                  {70, 64, 300, T, N},    // Y in place; the last X panel would overrun: gathered
                  {70, 64, 300, T, N},    // ... with padding past m: X read as vectors
                  {70, 45, 300, N, N},    // X gathered; Y's last panel would overrun: packed
                  {13, 160, 90, N, N},    // C^T: X = B^T as vectors, Y = A^T packed
                  {13, 161, 90, T, T},    // C^T: X = B^T gathered, Y = A^T in place (padded)
                  {65, 40, 4200, N, T},   // K-blocks
                  {98, 161, 600, N, T},   // grouped tiles, depth blocks: X gathered in place
                  {49, 161, 600, T, N},   // ... X (A^T) in place as vectors (padding past m)
                  {64, 198, 1100, T, N}}; // ... few columns: groups of 3, one launch over K
  cases[3].pad = 2;
  cases[6].pad = 19;
  cases[7].bias = true;
  cases[7].beta = 0.0f;
  cases[9].pad = 7;
  cases[10].beta = 1.0f;
  for (const Case& c : cases) check(c);
  Case accumulate = cases[7];
  accumulate.bias = false;
  accumulate.beta = 1.0f;
  check(accumulate);
}

// beta = 0 ignores NaN in C, beta = 1 accumulates (parameter gradients), long K.
TEST_P(GemmTest, HandlesAlphaBetaAndLongK) {
  for (int m : {20, 129})
    for (float beta : {0.0f, 1.0f, -0.25f})
      for (int k : {1, 256, 257, 600}) {
        Case c{m, 40, k, m == 20 ? Trans::yes : Trans::no, Trans::no};
        c.alpha = beta == 1.0f ? 1.0f : -1.5f;
        c.beta = beta;
        check(c);
      }
  Case packed_transposed{129, 33, 600, Trans::yes, Trans::yes};
  packed_transposed.pad = 3;
  packed_transposed.offset = 5;
  check(packed_transposed);
}

// The bias epilogue (linear layers): bias[j] on every row, with partial tiles, strides and
// offsets, on both the direct and the transposed (few rows) product; beta = 0 with NaN in C.
TEST_P(GemmTest, AddsBiasToEveryRow) {
  for (int m : {37, 13, 1})
    for (Trans tb : {Trans::no, Trans::yes}) {
      Case c{m, 45, 70, Trans::no, tb};
      c.pad = 3;
      c.offset = 2;
      c.beta = 0.0f;
      c.bias = true;
      check(c);
    }
  Case wide{64, 192, 33, Trans::yes, Trans::no};
  wide.beta = 0.0f;
  wide.bias = true;
  check(wide);
}

TEST_P(GemmTest, BiasNeedsBetaZeroAndNElements) {
  Guarded a({4, 4}, "A"), b({4, 4}, "B"), c({4, 4}, "C"), bias({4}, "bias"), short_bias({3}, "b3");
  const GemmShape s = dense_gemm(Trans::no, Trans::no, 4, 4, 4);
  for (const auto& [beta, t] : {std::pair<float, const Guarded*>{0.5f, &bias}, {0.0f, &short_bias}}) {
    try {
      gemm_on(GetParam(), ctx(), s, 1.0f, a, b, beta, c, t->tensor());
      FAIL() << "expected an error";
    } catch (const Error& e) {
      EXPECT_EQ(e.status(), Status::invalid_argument);
      EXPECT_NE(std::string(e.what()).find("bias"), std::string::npos) << e.what();
    }
  }
}

TEST_P(GemmTest, StridedBatchedMatchesReference) {
  struct BatchCase {
    int batch, m, n, k;
    Trans ta, tb;
    bool shared_b;  // stride_b = 0: every item multiplies by the same B
    float beta;
  };
  // Attention shapes (scores Q K^T and weights times V) plus edges, a broadcast operand, items
  // large enough for the packed kernel to pack A, and grouped tiles over two depth blocks (one
  // with a shared B).
  const BatchCase cases[] = {{6, 49, 49, 64, Trans::no, Trans::yes, false, 0.0f},
                             {3, 49, 64, 49, Trans::no, Trans::no, false, 1.0f},
                             {4, 17, 33, 65, Trans::yes, Trans::yes, false, 0.5f},
                             {5, 40, 9, 15, Trans::yes, Trans::no, true, 0.0f},
                             {3, 7, 50, 20, Trans::no, Trans::yes, true, 0.5f},
                             {2, 65, 33, 1100, Trans::no, Trans::no, false, 1.0f},
                             {3, 98, 200, 300, Trans::yes, Trans::no, false, 0.5f},
                             {4, 49, 520, 300, Trans::no, Trans::yes, true, 0.0f}};
  for (const auto& bc : cases) {
    const uint64_t seed = fresh_seed();
    SCOPED_TRACE("batch=" + std::to_string(bc.batch) + " m=" + std::to_string(bc.m) +
                 " n=" + std::to_string(bc.n) + " k=" + std::to_string(bc.k) + " " +
                 trans_name(bc.ta) + trans_name(bc.tb) + " seed=" + std::to_string(seed));
    const int a_rows = bc.ta == Trans::no ? bc.m : bc.k, a_cols = bc.ta == Trans::no ? bc.k : bc.m;
    const int b_rows = bc.tb == Trans::no ? bc.k : bc.n, b_cols = bc.tb == Trans::no ? bc.n : bc.k;
    const int b_items = bc.shared_b ? 1 : bc.batch;
    // Items sit a little further apart than they need to (stride > size), 7 elements in.
    const size_t stride_a = a_rows * a_cols + 3, stride_b = bc.shared_b ? 0 : b_rows * b_cols + 1;
    const size_t stride_c = bc.m * bc.n + 2;
    const ref::Vec av = random_vec(7 + bc.batch * stride_a, seed);
    const ref::Vec bv = random_vec(7 + b_items * (b_rows * b_cols + 1), seed + 1);
    const ref::Vec cv = random_vec(7 + bc.batch * stride_c, seed + 2);
    Guarded ga({av.size()}, "A"), gb({bv.size()}, "B"), gc({cv.size()}, "C");
    ga.set(av);
    gb.set(bv);
    gc.set(cv);
    auto item = [](const ref::Vec& v, size_t at, int rows, int cols) {
      return ref::Mat(Eigen::Map<const ref::Mat>(v.data() + at, rows, cols));
    };
    auto view = [](const Guarded& g, int64_t n) {
      return g.tensor().view(7, {n - 7}, g.tensor().name);
    };
    gemm_strided_batched_on(GetParam(), ctx(), dense_gemm(bc.ta, bc.tb, bc.m, bc.n, bc.k), 0.5f,
                            view(ga, av.size()), stride_a, view(gb, bv.size()), stride_b, bc.beta,
                            view(gc, cv.size()), stride_c, bc.batch);
    const ref::Vec got = gc.get();
    ref::Vec want = cv;  // the gaps between items keep their values
    for (int i = 0; i < bc.batch; ++i) {
      const ref::Mat prod = 0.5 * op(item(av, 7 + i * stride_a, a_rows, a_cols), bc.ta) *
                            op(item(bv, 7 + i * stride_b, b_rows, b_cols), bc.tb);
      const ref::Mat old = item(cv, 7 + i * stride_c, bc.m, bc.n);
      Eigen::Map<ref::Mat>(want.data() + 7 + i * stride_c, bc.m, bc.n) =
          prod + double{bc.beta} * old;
    }
    expect_nmse(got, want, kBound, "gemm_strided_batched");
  }
}

TEST_P(GemmTest, SameInputsGiveBitIdenticalOutputs) {
  const uint64_t seed = fresh_seed();
  const ref::Mat a = random_mat(40, 300, seed), b = random_mat(300, 50, seed + 1);
  Guarded ga({40, 300}, "A"), gb({300, 50}, "B"), c1({40, 50}, "C1"), c2({40, 50}, "C2");
  ga.set(a);
  gb.set(b);
  const GemmShape s = dense_gemm(Trans::no, Trans::no, 40, 50, 300);
  gemm_on(GetParam(), ctx(), s, 1.0f, ga, gb, 0.0f, c1);
  gemm_on(GetParam(), ctx(), s, 1.0f, ga, gb, 0.0f, c2);
  EXPECT_TRUE(c1.get() == c2.get());
}

// Benchmarks' GFLOP/s rest on this count: 2 m n k per product, times the batch; empty products
// and refused calls count nothing.
TEST_P(GemmTest, CountsTwoMNKFlopsPerProduct) {
  Guarded a({17, 65}, "A"), b({65, 33}, "B"), c({3 * 17 * 33}, "C");
  a.set(random_vec(17 * 65, fresh_seed()));
  b.set(random_vec(65 * 33, fresh_seed()));
  const uint64_t before = ctx().gemm_flop_count();
  gemm_on(GetParam(), ctx(), dense_gemm(Trans::no, Trans::no, 17, 33, 65), 1.0f, a, b, 0.0f, c);
  EXPECT_EQ(ctx().gemm_flop_count() - before, uint64_t{2 * 17 * 33 * 65});
  gemm_strided_batched_on(GetParam(), ctx(), dense_gemm(Trans::no, Trans::no, 17, 33, 65), 1.0f, a,
                          0, b, 0, 0.0f, c, 17 * 33, 3);
  EXPECT_EQ(ctx().gemm_flop_count() - before, uint64_t{4 * 2 * 17 * 33 * 65});
  gemm_on(GetParam(), ctx(), dense_gemm(Trans::no, Trans::no, 0, 33, 65), 1.0f, a, b, 0.0f, c);
  EXPECT_THROW(gemm_on(GetParam(), ctx(), dense_gemm(Trans::no, Trans::no, 17, 33, 66), 1.0f, a, b,
                       0.0f, c),
               Error);
  EXPECT_EQ(ctx().gemm_flop_count() - before, uint64_t{4 * 2 * 17 * 33 * 65});
}

TEST_P(GemmTest, UndersizedOperandIsAnError) {
  Guarded a({4, 4}, "A"), b({4, 4}, "B"), c({4, 3}, "C");
  try {
    gemm_on(GetParam(), ctx(), dense_gemm(Trans::no, Trans::no, 4, 4, 4), 1.0f, a, b, 0.0f, c);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("'C'"), std::string::npos) << e.what();
  }
  GemmShape short_ld = dense_gemm(Trans::no, Trans::no, 4, 4, 4);
  short_ld.lda = 3;
  EXPECT_THROW(gemm_on(GetParam(), ctx(), short_ld, 1.0f, a, b, 0.0f, a), Error);
  EXPECT_THROW(gemm_strided_batched_on(GetParam(), ctx(), dense_gemm(Trans::no, Trans::no, 2, 2, 2),
                                       1.0f, a, 4, b, 4, 0.0f, c, 0, 2),
               Error);
}

INSTANTIATE_TEST_SUITE_P(Backends, GemmTest,
                         ::testing::Values(GemmBackend::clblast, GemmBackend::packed),
                         [](const auto& info) {
                           return std::string(gemm_backend_name(info.param));
                         });

// The packed kernel's API for pre-packing: B packed once into a caller's tensor serves two GEMMs.
TEST(GemmPacked, PackedOperandIsReusableAndItsTensorIsChecked) {
  const uint64_t seed = fresh_seed();
  SCOPED_TRACE("seed=" + std::to_string(seed));
  const int m = 19, n = 45, k = 70;
  const GemmShape s = dense_gemm(Trans::no, Trans::yes, m, n, k);
  const ref::Mat w = random_mat(n, k, seed);
  Guarded gw({n, k}, "W"),
      packed({static_cast<int64_t>(gemm_cpu::packed_b_layout(s, 0, 1).size())}, "W packed");
  gw.set(w);
  const gemm_cpu::PackedOperand pw = gemm_cpu::pack_b(ctx(), s, gw, 0, 1, packed);
  for (int round = 0; round < 2; ++round) {
    const ref::Mat x = random_mat(m, k, seed + 1 + round);
    Guarded gx({m, k}, "X"), gy({m, n}, "Y"),
        px({static_cast<int64_t>(gemm_cpu::packed_a_layout(s, 0, 1).size())}, "X packed");
    gx.set(x);
    gemm_cpu::gemm_packed(ctx(), s, 1.0f, gemm_cpu::pack_a(ctx(), s, gx, 0, 1, px), pw, 0.0f, gy, 0,
                          1);
    expect_nmse(gy.get_mat(m, n), x * w.transpose(), kBound, "gemm_packed");
  }
  Guarded small({16}, "small");
  EXPECT_THROW(gemm_cpu::pack_b(ctx(), s, gw, 0, 1, small), Error);
}

// Restores COAMD_GEMM after a test that sets it.
class GemmEnv {
 public:
  GemmEnv() {
    const char* v = std::getenv("COAMD_GEMM");
    had_ = v != nullptr;
    if (had_) saved_ = v;
  }
  ~GemmEnv() {
    if (had_)
      setenv("COAMD_GEMM", saved_.c_str(), 1);
    else
      unsetenv("COAMD_GEMM");
  }

 private:
  bool had_ = false;
  std::string saved_;
};

TEST(GemmSelect, CpuDevicesUseThePackedKernelAndTheEnvironmentOverrides) {
  GemmEnv restore;
  unsetenv("COAMD_GEMM");
  EXPECT_EQ(select_gemm_backend(ctx()),
            ctx().info().is_cpu() ? GemmBackend::packed : GemmBackend::clblast);
  setenv("COAMD_GEMM", "clblast", 1);
  EXPECT_EQ(select_gemm_backend(ctx()), GemmBackend::clblast);
  setenv("COAMD_GEMM", "packed", 1);
  EXPECT_EQ(select_gemm_backend(ctx()), GemmBackend::packed);
  setenv("COAMD_GEMM", "fast", 1);
  try {
    select_gemm_backend(ctx());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.status(), Status::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("COAMD_GEMM"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace coamd::test
