#include "blas/gemm_cpu.h"

#include <algorithm>
#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

#include "ops/check.h"

namespace coamd::gemm_cpu {
namespace {

// K per launch when the operand streamed past the tiles would not stay in L2 over all of K: each
// block reads and writes C once more, which costs more than streaming the operand from L3. Quiet
// 2-core AMD EPYC (AVX-512), 2026-12-24: 4096 against 256 took 6272 x 1024 x 1024 from 37.4 to
// 33.5 ms, 12544 x 512 x 1536 from 61.5 to 54.0 and 1024 x 1024 x 6272 from 37.3 to 34.3; no
// blocking at all made the last 42 ms.
constexpr size_t kDepthBlock = 4096;

// Bytes of the streamed operand that stay in L2 (1-2 MiB per core on the machines measured) over
// all of K, so that one launch does the whole product and C is written once; past them K is split
// into kDepthBlock blocks, the operand streaming from L3.
constexpr size_t kStreamBytes = 1 << 20;

// An operand is read in place when it is small (at most this many elements: it stays in cache,
// and packing it would cost as much as the product, as for attention's 49 x 64 heads) or re-read
// by few panels of the other operand (packing reads it once more than the tiles do): at most
// kFewRereadsX column panels for X, kFewRereadsY row panels for Y (in place, Y's rows for
// consecutive k lie a row of B apart, which costs more than X's gather: 0.8 -> 0.65 of OpenBLAS
// at 6272 x 1024 x 1024 NN).
constexpr size_t kInPlace = 64 * 1024;
constexpr size_t kFewRereadsX = 4;
constexpr size_t kFewRereadsY = 16;

// With at most this many rows of op(A) (one B panel), C^T = B^T A^T is computed instead, so that
// the large op(B) is read in place rather than packed (32 x 1024 x 6144 spends half its time
// packing B otherwise).
constexpr size_t kSwapRows = 32;

// With fewer rows than columns, a work-item computes the tiles of up to kMaxGroup X panels
// (MAX_GROUP in the kernel: their partial sums) against one Y panel, in depth blocks of
// kGroupDepth: the Y panel's block (32 KiB) stays in L1 (48 KiB) beside one X panel's block while
// the group's X panels pass it, instead of streaming all of K from L2 for every tile. The launch
// keeps at least kItemsPerUnit work-items per compute unit so that PoCL's scheduler can balance
// the cores (64 x 198 x 4096 as 7 work-items of 8 panels took 1.2x the process CPU time of 56
// single tiles, one run under load).
constexpr size_t kMaxGroup = 8;
constexpr size_t kGroupDepth = 256;
constexpr size_t kItemsPerUnit = 8;
// Grouped tiles only while the column operand (the weight) is at most this large: they measured
// 1.15-1.39x faster than single tiles at 49-196 x 512 x 1536 (6 MiB and under), mixed (0.59-1.9x
// by run order) at 1792 x 1792 and slower in every run at 4096 x 1024 (49 rows: 7.07 against
// 5.11 ms), on a shared Intel Xeon at load 9-12; on a quiet AMD EPYC the two paths were level
// (0.98-1.02) at 49-392 x 1792 x 1792, 49-392 x 4096 x 1024 and 1568 x 4096 x 1024.
constexpr size_t kGroupMaxWeightBytes = size_t(6) << 20;

// The grouped-tile path: fewer rows than columns and a weight within kGroupMaxWeightBytes.
bool grouped_tiles(size_t rows, size_t cols, size_t k) {
  return rows < cols && cols * k * sizeof(float) <= kGroupMaxWeightBytes;
}

// Depth of p handled by one work-item of the packing kernels (PACK_DEPTH in the kernel).
constexpr size_t kPackDepth = 16;

size_t ceil_div(size_t a, size_t b) { return (a + b - 1) / b; }

// The GEMM only reads its operands: without their parameter versions, passing them to a kernel
// does not mark them written (Context::launch), which would make every cached packing stale.
Tensor read_only(const Tensor& t) {
  Tensor r = t;
  r.param_versions.reset();
  return r;
}

int as_int(size_t n) { return ops::checked_int("gemm", static_cast<int64_t>(n)); }

// Row and column strides of op(X) for a row-major X with leading dimension ld.
struct Strides {
  size_t rs, cs;
};
Strides op_strides(Trans t, size_t ld) { return t == Trans::yes ? Strides{1, ld} : Strides{ld, 1}; }

PackedOperand layout(size_t rows, size_t depth, size_t width, size_t stride, size_t batch) {
  PackedOperand p;
  p.rows = rows;
  p.depth = depth;
  p.width = width;
  p.panels = ceil_div(rows, width);
  p.shared = stride == 0;
  p.items = p.shared ? 1 : batch;
  return p;
}

// X is rows x depth with X(i, p) at x[i * rs + p * cs]: op(A) itself, or op(B) transposed. One
// of the strides is 1 (GEMM operands are row-major), which picks the packing kernel.
PackedOperand pack(Context& ctx, PackedOperand p, const Tensor& x, size_t rs, size_t cs,
                   size_t stride, const Tensor& into) {
  if (static_cast<size_t>(into.numel()) < p.size())
    fail(Status::invalid_argument, "gemm pack: tensor '" + into.name + "' " +
                                       shape_string(into.shape) + " is smaller than the " +
                                       std::to_string(p.size()) + " elements packed '" + x.name +
                                       "' needs");
  p.data = into;
  if (p.size() == 0) return p;
  const size_t panel_rows = static_cast<size_t>(as_int(p.panels * p.items));
  const size_t chunks = ceil_div(p.depth, kPackDepth);
  const Range range =
      rs == 1 ? Range::grid(panel_rows, chunks, 16, 1) : Range::grid(chunks, panel_rows, 16, 1);
  ctx.launch("gemm_packed", rs == 1 ? "gemm_pack_copy" : "gemm_pack_transpose", range, p.data,
             read_only(x),
             as_int(p.rows), as_int(p.depth), as_int(rs == 1 ? cs : rs), as_int(p.width),
             as_int(p.panels), as_int(p.items), static_cast<uint64_t>(stride),
             static_cast<uint64_t>(p.item_stride()));
  return p;
}

// Scratch for the packed operands of gemm_strided_batched, two slots per OpenCL context, grown on
// demand: a fresh buffer per call costs a page fault per 4 KiB touched (about a tenth of a large
// GEMM on PoCL). Reuse is safe because a Context has one in-order queue. Entries hold a
// reference to their cl::Context, so a context's handle is never reused while its entry exists;
// the scratch lives until the process ends.
Tensor scratch(Context& ctx, int slot, size_t elements) {
  struct Entry {
    cl::Context context;
    Tensor slots[2];
  };
  static std::mutex mutex;
  static std::map<cl_context, Entry> entries;
  std::lock_guard<std::mutex> lock(mutex);
  Entry& e = entries[ctx.cl_context()()];
  e.context = ctx.cl_context();
  Tensor& t = e.slots[slot];
  const size_t have = t.empty() ? 0 : static_cast<size_t>(t.numel());
  if (have < std::max<size_t>(elements, 1))
    t = make_tensor(ctx, {static_cast<int64_t>(std::max<size_t>(elements, 1))},
                    slot == 0 ? "gemm scratch A" : "gemm scratch B");
  return t;
}

// Packed copies of parameter operands, so that a weight is packed once per update rather than on
// every call (issue 5). An entry is valid while the operand's param_version equals the stamp it
// was packed at: every write to parameters changes it (tensor.h). Entries are per OpenCL context,
// held like scratch(); what enters a full cache is decided by admit().
std::atomic<size_t> capacity_setting{kAutoPackCacheCapacity};

size_t capacity_of(const Context& ctx) {
  const size_t set = capacity_setting;
  if (set != kAutoPackCacheCapacity) return set;
  return std::max<size_t>(kMinPackCacheBytes, static_cast<size_t>(ctx.info().global_memory / 4));
}

struct PackKey {
  cl_mem buffer;
  size_t offset, rows, depth, width, rs, cs, stride, items;
  bool operator<(const PackKey& o) const {
    return std::tie(buffer, offset, rows, depth, width, rs, cs, stride, items) <
           std::tie(o.buffer, o.offset, o.rows, o.depth, o.width, o.rs, o.cs, o.stride, o.items);
  }
};

struct PackEntry {
  PackedOperand packed;
  uint64_t stamp = 0;                     // param_version packed; 0: contents invalid
  std::weak_ptr<ParamVersions> owner;     // expired: the store is gone, the entry is useless
  uint64_t last_use = 0;
};

struct PackCache {
  cl::Context context;
  std::map<PackKey, PackEntry> entries;
  std::map<PackKey, uint64_t> declined;  // operands refused room, and the clock when last refused
  size_t bytes = 0;
  uint64_t clock = 0;
};

// Bounds `declined`: past this many (far more than a model's weights) it starts afresh.
constexpr size_t kMaxDeclined = 1 << 14;

std::mutex cache_mutex;
std::map<cl_context, PackCache> caches;
std::map<cl_context, PackCacheStats> cache_stats;  // kept when a cache is dropped

size_t entry_bytes(const PackEntry& e) { return static_cast<size_t>(e.packed.data.numel()) * 4; }

// Drops the entries of stores that are gone, in every context, and the caches left empty (with
// their cl::Context reference), so a dead context's packings do not wait for the process's end.
void drop_dead_entries() {
  for (auto c = caches.begin(); c != caches.end();) {
    for (auto it = c->second.entries.begin(); it != c->second.entries.end();) {
      if (!it->second.owner.expired()) {
        ++it;
        continue;
      }
      c->second.bytes -= entry_bytes(it->second);
      it = c->second.entries.erase(it);
    }
    c = c->second.entries.empty() ? caches.erase(c) : std::next(c);
  }
}

// Whether a packing of `need` bytes for `key` enters the cache. When it does not fit, it may evict
// only entries last used before `key` was last refused room: colder than the newcomer. A loop over
// more weights than fit (`paper` generation: 1.6 GB of them beside a 1 GiB cache) so keeps those
// that fit and packs the rest in scratch, where plain LRU evicted every packing just before its
// next use and hit nothing; a new set of weights displaces an idle one at its second use.
// Evicting waits for the queue: an OpenCL buffer is freed only once the commands queued on it have
// run, and a generation queues thousands before it waits, so without the finish every evicted
// packing stayed allocated (`coamd generate` on `paper` grew past 24 GB).
bool admit(Context& ctx, PackCache& c, const PackKey& key, size_t need, size_t capacity) {
  if (c.bytes + need <= capacity) {
    c.declined.erase(key);
    return true;
  }
  const auto refused = c.declined.find(key);
  const uint64_t refused_at = refused == c.declined.end() ? 0 : refused->second;
  std::vector<std::map<PackKey, PackEntry>::iterator> coldest;
  for (auto it = c.entries.begin(); it != c.entries.end(); ++it)
    if (it->second.last_use < refused_at) coldest.push_back(it);
  std::sort(coldest.begin(), coldest.end(),
            [](const auto& a, const auto& b) { return a->second.last_use < b->second.last_use; });
  size_t evicted = 0, freed = 0;
  while (c.bytes - freed + need > capacity && evicted < coldest.size())
    freed += entry_bytes(coldest[evicted++]->second);
  if (c.bytes - freed + need > capacity) {
    if (c.declined.size() >= kMaxDeclined) c.declined.clear();
    c.declined[key] = ++c.clock;
    return false;
  }
  ctx.finish();
  for (size_t i = 0; i < evicted; ++i) c.entries.erase(coldest[i]);
  c.bytes -= freed;
  c.declined.erase(key);
  return true;
}

// Whether pack_operand keeps X's packing as p in the cache: X is a parameter, p not too large.
bool cacheable(const Context& ctx, const PackedOperand& p, const Tensor& x) {
  return param_version(x) != 0 && p.size() * 4 <= capacity_of(ctx);
}

// X packed as p: from the cache when X is a parameter (packing it there on a miss), else into
// scratch slot `slot`.
PackedOperand pack_operand(Context& ctx, const PackedOperand& p, const Tensor& x, size_t rs,
                           size_t cs, size_t stride, int slot) {
  const uint64_t version = param_version(x);
  const size_t bytes = p.size() * 4;
  if (!cacheable(ctx, p, x))
    return pack(ctx, p, x, rs, cs, stride, scratch(ctx, slot, p.size()));
  std::lock_guard<std::mutex> lock(cache_mutex);
  const PackKey key{x.buffer(), x.offset, p.rows, p.depth, p.width, rs, cs, stride, p.items};
  PackCache* c = nullptr;
  PackEntry* e = nullptr;
  const auto found = caches.find(ctx.cl_context()());
  if (found != caches.end()) {
    c = &found->second;
    const auto it = c->entries.find(key);
    // An entry of a dead store (whose buffer handle a new store got) counts as a miss, so the
    // dead store's other packings are dropped below as well.
    if (it != c->entries.end() && !it->second.owner.expired()) {
      if (it->second.stamp == version) {
        it->second.last_use = ++c->clock;
        ++cache_stats[ctx.cl_context()()].hits;
        return it->second.packed;
      }
      e = &it->second;  // stale: repacked in its own buffer below
    }
  }
  if (e == nullptr) {
    // The cache grows only here, so this is where dead stores' packings are dropped (not on
    // every repack, which training does for each weight at every step).
    drop_dead_entries();
    c = &caches[ctx.cl_context()()];
    c->context = ctx.cl_context();
    if (!admit(ctx, *c, key, bytes, capacity_of(ctx))) {
      ++cache_stats[ctx.cl_context()()].declined;
      return pack(ctx, p, x, rs, cs, stride, scratch(ctx, slot, p.size()));
    }
    PackEntry fresh;
    fresh.packed.data = make_tensor(ctx, {static_cast<int64_t>(std::max<size_t>(p.size(), 1))},
                                    "gemm packed '" + x.name + "'");
    e = &c->entries.emplace(key, std::move(fresh)).first->second;
    c->bytes += entry_bytes(*e);
  }
  e->stamp = 0;  // until the pack below is enqueued
  e->packed = pack(ctx, p, x, rs, cs, stride, e->packed.data);
  e->stamp = version;
  e->owner = x.param_versions;
  e->last_use = ++c->clock;
  ++cache_stats[ctx.cl_context()()].packs;
  return e->packed;
}

}  // namespace

void set_pack_cache_capacity(size_t bytes) { capacity_setting = bytes; }

size_t pack_cache_capacity(Context& ctx) { return capacity_of(ctx); }

PackCacheStats pack_cache_stats(Context& ctx) {
  std::lock_guard<std::mutex> lock(cache_mutex);
  const auto counted = cache_stats.find(ctx.cl_context()());
  PackCacheStats s = counted == cache_stats.end() ? PackCacheStats() : counted->second;
  const auto it = caches.find(ctx.cl_context()());
  if (it != caches.end()) {
    s.entries = it->second.entries.size();
    s.bytes = it->second.bytes;
  }
  return s;
}

PackedOperand packed_a_layout(const GemmShape& s, size_t stride_a, size_t batch) {
  return layout(s.m, s.k, kPanelRows, stride_a, batch);
}

PackedOperand packed_b_layout(const GemmShape& s, size_t stride_b, size_t batch) {
  return layout(s.n, s.k, kPanelCols, stride_b, batch);
}

PackedOperand pack_a(Context& ctx, const GemmShape& s, const Tensor& a, size_t stride_a,
                     size_t batch, const Tensor& into) {
  const Strides x = op_strides(s.trans_a, s.lda);
  return pack(ctx, packed_a_layout(s, stride_a, batch), a, x.rs, x.cs, stride_a, into);
}

PackedOperand pack_b(Context& ctx, const GemmShape& s, const Tensor& b, size_t stride_b,
                     size_t batch, const Tensor& into) {
  const Strides x = op_strides(s.trans_b, s.ldb);  // of op(B); the packed matrix is its transpose
  return pack(ctx, packed_b_layout(s, stride_b, batch), b, x.cs, x.rs, stride_b, into);
}

namespace {

// One operand of the tile kernel's product T = X Y: X gives 8 rows per panel, Y 32 columns. Panel
// q starts at data + q * panel; within it X(r, p) lies at [r * rs + p * cs] and Y(p, j) at
// [p * cs + j] (rs = 1). vec (X only): the 8 values for one p may be read as one vector.
struct Side {
  Tensor data;
  size_t panels, panel, rs, cs, item_stride;
  bool vec;
};

Side packed_side(const PackedOperand& p) {
  return {p.data, p.panels, p.depth * p.width, 1, p.width, p.item_stride(), true};
}

// Z (rows x depth, Z(i, p) at z[i * x.rs + p * x.cs], items `stride` apart) read in place in
// panels of `width` rows. full: every panel may be read whole, i.e. the rows past the last one
// lie inside the tensor (their values only reach results that are never stored).
Side in_place_side(const Tensor& z, size_t rows, size_t depth, Strides x, size_t width,
                   size_t stride, size_t batch, bool* full) {
  const size_t panels = ceil_div(rows, width);
  const size_t reach = (batch - 1) * stride + (panels * width - 1) * x.rs + (depth - 1) * x.cs + 1;
  *full = depth > 0 && reach <= static_cast<size_t>(z.numel());
  return {read_only(z), panels, width * x.rs, x.rs, x.cs, stride, false};
}

// X panels per work-item (the kernel's group) when X has fewer rows than Y has columns: as many
// as fit its partial sums (kMaxGroup), fewer where the launch would otherwise have under
// kItemsPerUnit work-items per compute unit, split evenly (13 panels: 7 and 6, not 8 and 5).
size_t tile_group(size_t x_panels, size_t y_panels, size_t batch, size_t units) {
  const size_t enough = kItemsPerUnit * std::max<size_t>(units, 1);
  size_t groups = ceil_div(x_panels, kMaxGroup);
  while (groups < x_panels && groups * y_panels * batch < enough) ++groups;
  return ceil_div(x_panels, groups);
}

// alpha * X Y (rows x cols, depth k) + beta * C, element (i, j) to c[i * cx.rs + j * cx.cs];
// bias_mode as in the kernel.
void tiles(Context& ctx, size_t rows, size_t cols, size_t k, float alpha, const Side& x,
           const Side& y, float beta, const Tensor& c, Strides cx, size_t stride_c, size_t batch,
           const Tensor& bias, int bias_mode) {
  // Stream the operand with fewer rows (from L2 within kStreamBytes, else from L3); the other's
  // panel stays in L1.
  // With fewer rows, a work-item takes a group of X panels and goes over them in depth blocks,
  // the Y panel's block staying in L1 (one launch over all of K).
  const bool x_fast = rows < cols;
  const size_t group =
      grouped_tiles(rows, cols, k) ? tile_group(x.panels, y.panels, batch, ctx.info().compute_units) : 1;
  const size_t x_groups = ceil_div(x.panels, group);
  const size_t fast = x_fast ? x_groups : y.panels;
  const size_t slow = static_cast<size_t>(as_int((x_fast ? y.panels : x_groups) * batch));
  const size_t streamed = (x_fast ? x.panels * kPanelRows : y.panels * kPanelCols) * 4;
  const size_t whole = std::max<size_t>(k, 1);
  const size_t block = group > 1 || streamed * k <= kStreamBytes ? whole : kDepthBlock;
  const size_t depth_block = group > 1 ? kGroupDepth : whole;
  // K = 0 still runs one (empty) block: C = beta * C (+ bias).
  for (size_t k0 = 0; k0 == 0 || k0 < k; k0 += block) {
    const bool first = k0 == 0;
    ctx.launch("gemm_packed", group > 1 ? "gemm_packed_group" : "gemm_packed_tile",
               Range::grid(fast, slow, 1, 1), c, x.data, y.data,
               bias.empty() ? c : bias, as_int(rows), as_int(cols), as_int(k0),
               as_int(std::min(block, k - k0)), as_int(cx.rs), as_int(cx.cs), as_int(x.panels),
               as_int(y.panels), as_int(batch), static_cast<int>(x_fast),
               static_cast<int>(x.vec), static_cast<uint64_t>(x.panel), as_int(x.rs),
               as_int(x.cs), static_cast<uint64_t>(y.panel), as_int(y.cs),
               static_cast<uint64_t>(stride_c), static_cast<uint64_t>(x.item_stride),
               static_cast<uint64_t>(y.item_stride), first ? bias_mode : 0, alpha,
               first ? beta : 1.0f, as_int(group), as_int(depth_block));
  }
}

}  // namespace

void gemm_packed(Context& ctx, const GemmShape& s, float alpha, const PackedOperand& a,
                 const PackedOperand& b, float beta, const Tensor& c, size_t stride_c,
                 size_t batch) {
  require(a.width == kPanelRows && b.width == kPanelCols && a.rows == s.m && b.rows == s.n &&
              a.depth == s.k && b.depth == s.k,
          "gemm_packed: packed operands do not match the shape of C '" + c.name + "'");
  require((a.shared || batch <= a.items) && (b.shared || batch <= b.items),
          "gemm_packed: packed operands hold fewer items than the batch of C '" + c.name + "'");
  if (s.m == 0 || s.n == 0 || batch == 0) return;
  tiles(ctx, s.m, s.n, s.k, alpha, packed_side(a), packed_side(b), beta, c, {s.ldc, 1}, stride_c,
        batch, Tensor(), 0);
}

void gemm_strided_batched(Context& ctx, const GemmShape& s, float alpha, const Tensor& a,
                          size_t stride_a, const Tensor& b, size_t stride_b, float beta,
                          const Tensor& c, size_t stride_c, size_t batch, const Tensor& bias) {
  const Strides xa = op_strides(s.trans_a, s.lda), xb = op_strides(s.trans_b, s.ldb);
  // With few rows, C^T = op(B)^T op(A)^T: the large op(B) becomes X, which is read in place, and
  // the few rows of op(A) become Y; the tiles are stored transposed and the bias runs along rows.
  // Not when op(B) is a parameter (generation's x W^T at m = 1..32): the direct product then
  // streams it once, from its cached packing or in place, with op(A)'s few rows in L1, where the
  // transposed one computes 32-column tiles of which only m columns are stored (1 and 8 x 512 x
  // 1536: 0.47-0.50 -> 0.12-0.17 ms, README "Small-row GEMMs").
  const bool b_cached = cacheable(ctx, packed_b_layout(s, stride_b, batch), b);
  const bool swap = s.m <= kSwapRows && s.n > s.m && !b_cached;
  const size_t rows = swap ? s.n : s.m, cols = swap ? s.m : s.n;
  // X (rows x k) and Z = Y^T (cols x k) as matrices with their strides.
  const Tensor& xt = swap ? b : a;
  const Tensor& zt = swap ? a : b;
  const Strides xs = swap ? Strides{xb.cs, xb.rs} : xa, zs = swap ? xa : Strides{xb.cs, xb.rs};
  const size_t x_stride = swap ? stride_b : stride_a, z_stride = swap ? stride_a : stride_b;
  // Y is read in place where its 32 columns for one p are adjacent and it is small or re-read
  // by few row panels, packed otherwise.
  bool y_full = false;
  Side y = in_place_side(zt, cols, s.k, zs, kPanelCols, z_stride, batch, &y_full);
  const bool y_rereads = cols * s.k > kInPlace && ceil_div(rows, kPanelRows) > kFewRereadsY;
  if (zs.rs != 1 || !y_full || y_rereads) {
    const PackedOperand layout_y = layout(cols, s.k, kPanelCols, z_stride, batch);
    y = packed_side(pack_operand(ctx, layout_y, zt, zs.rs, zs.cs, z_stride, 1));
  }
  bool x_full = false;
  Side x = in_place_side(xt, rows, s.k, xs, kPanelRows, x_stride, batch, &x_full);
  x.vec = xs.rs == 1 && x_full;
  // X is packed when it is large and re-read by many Y panels, except for the grouped tiles
  // (fewer rows than columns) over contiguous rows of X (x W^T, x W): the in-place gather costs as
  // many loads as packed panels, and packing costs a launch and a pass over X (generation's 49-392
  // rows). Where instead the 8 values per k are adjacent (op(A) = A^T), a panel in place spans
  // twice the cache lines and packing still pays.
  const bool x_rows_in_place = grouped_tiles(rows, cols, s.k) && xs.cs == 1;
  if (!x_rows_in_place && rows * s.k > kInPlace && y.panels > kFewRereadsX) {
    const PackedOperand layout_x = layout(rows, s.k, kPanelRows, x_stride, batch);
    x = packed_side(pack_operand(ctx, layout_x, xt, xs.rs, xs.cs, x_stride, 0));
  }
  tiles(ctx, rows, cols, s.k, alpha, x, y, beta, c, swap ? Strides{1, s.ldc} : Strides{s.ldc, 1},
        stride_c, batch, read_only(bias), bias.empty() ? 0 : swap ? 2 : 1);
}

}  // namespace coamd::gemm_cpu
