#include "eval/recognition.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include "data/bvh.h"
#include "data/canonicalize.h"
#include "data/class_labels.h"
#include "data/motion_split.h"
#include "data/npy.h"
#include "data/skeleton.h"
#include "generate/bundle.h"
#include "runtime/error.h"

namespace coamd::eval {
namespace {

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

void unit_rows(Embeddings& e) {
  for (int i = 0; i < e.rows; ++i) {
    float* r = e.values.data() + size_t(i) * e.dims;
    double sum = 0;
    for (int d = 0; d < e.dims; ++d) sum += double(r[d]) * r[d];
    const float scale = sum > 0 ? static_cast<float>(1.0 / std::sqrt(sum)) : 0.0f;
    for (int d = 0; d < e.dims; ++d) r[d] *= scale;
  }
}

float cosine(const float* a, const float* b, int dims) {
  double s = 0;
  for (int d = 0; d < dims; ++d) s += double(a[d]) * b[d];
  return static_cast<float>(s);
}

// Rank (0 = best) of candidate `target` for query `q` among candidates [first, last).
int rank_of(const Embeddings& queries, int q, const Embeddings& candidates, int target, int first, int last) {
  const float own = cosine(queries.row(q), candidates.row(target), queries.dims);
  int rank = 0;
  for (int j = first; j < last; ++j)
    if (j != target && cosine(queries.row(q), candidates.row(j), queries.dims) > own) ++rank;
  return rank;
}

// Top-1 recognition: the share of labelled clips whose most similar class text is one of theirs.
double top1(const Embeddings& motions, const Embeddings& classes, const data::EntryClasses& truth) {
  return top1_share(truth.of_entry, [&](int i) { return top_matches(motions, i, classes, 1)[0].index; });
}

}  // namespace

int recognizer_max_frames(const train::MarCheckpoint& checkpoint) { return std::max(kMaxFrames, checkpoint.max_frames); }

data::Motion read_motion_file(const std::string& path, int joints, int max_frames, const std::string& joint_map) {
  data::Motion m;
  if (ends_with(path, ".npy")) {
    const auto a = data::read_npy<float>(path);
    const bool flat = a.shape.size() == 2 && a.shape[1] == int64_t(joints) * 3;
    const bool nested = a.shape.size() == 3 && a.shape[1] == joints && a.shape[2] == 3;
    if (!flat && !nested)
      fail(Status::invalid_argument, "'" + path + "': expected joint positions of shape (T, " + std::to_string(joints) +
                                         ", 3) or (T, " + std::to_string(joints * 3) + "), got " +
                                         shape_string(a.shape));
    m.frames = static_cast<int>(a.shape[0]);
    m.joints = joints;
    m.xyz = a.data;
  } else if (ends_with(path, ".bvh")) {
    require(!joint_map.empty(), "'" + path + "': a BVH file needs a joint map (--map, e.g. data/bandai.map)");
    const data::Skeleton& skeleton = data::smpl22();
    require(skeleton.num_joints() == joints, "'" + path + "': BVH import gives SMPL-22 joints, the model has " +
                                                 std::to_string(joints));
    data::BvhImportOptions options;
    options.canonicalize = true;
    m = data::import_bvh(data::read_bvh(path), data::read_joint_map(joint_map, skeleton), skeleton, options);
  } else {
    fail(Status::invalid_argument, "'" + path + "': a motion is a .npy or a .bvh file");
  }
  check_recognizer_motion(m, joints, max_frames, "'" + path + "'");
  return m;
}

void check_recognizer_motion(const data::Motion& m, int joints, int max_frames, const std::string& what) {
  require(m.joints == joints && m.xyz.size() == size_t(m.frames) * joints * 3,
          what + " has " + std::to_string(m.joints) + " joints; the recognizer takes " + std::to_string(joints));
  require(m.frames >= kMinFrames && m.frames <= max_frames,
          what + " has " + std::to_string(m.frames) + " frames; the recognizer takes " +
              std::to_string(kMinFrames) + " to " + std::to_string(max_frames));
  for (size_t i = 0; i < m.xyz.size(); ++i)
    require(std::isfinite(m.xyz[i]), what + ": non-finite value at frame " +
                                         std::to_string(i / (size_t(joints) * 3)) + ", joint " +
                                         std::to_string(i / 3 % joints));
}

std::vector<Match> recognize(Context& ctx, models::Recognizer& mar, const train::MarCheckpoint& checkpoint,
                             const data::Motion& motion, const std::vector<std::string>& labels, int top) {
  const std::vector<std::string>& names = labels.empty() ? checkpoint.classes : labels;
  require(!names.empty(), "recognize: '" + checkpoint.file.source() +
                              "' has no training classes: give label texts");
  require(top >= 1, "recognize: top must be at least 1, got " + std::to_string(top));
  check_recognizer_motion(motion, checkpoint.config.joints, recognizer_max_frames(checkpoint), "recognize: the motion");
  const auto e = embed_motions(ctx, mar, checkpoint.stats, {&motion}, models::kFused);
  return top_matches(e, 0, embed_texts(ctx, mar, names), top);
}

std::vector<Match> retrieve_motions(Context& ctx, models::Recognizer& mar, const train::MarCheckpoint& checkpoint,
                                    const std::string& text, const std::vector<const data::Motion*>& motions,
                                    int top) {
  require(!motions.empty(), "retrieve: no motions to search");
  require(top >= 1, "retrieve: top must be at least 1, got " + std::to_string(top));
  for (size_t i = 0; i < motions.size(); ++i)
    check_recognizer_motion(*motions[i], checkpoint.config.joints, recognizer_max_frames(checkpoint),
                            "retrieve: motion " + std::to_string(i));
  return top_matches(embed_texts(ctx, mar, {text}), 0,
                     embed_motions(ctx, mar, checkpoint.stats, motions, models::kFused), top);
}

std::array<Embeddings, models::kMarEmbeddings> embed_motions_all(Context& ctx, models::Recognizer& mar,
                                                                 const data::NormStats& stats,
                                                                 const std::vector<const data::Motion*>& motions,
                                                                 int batch) {
  require(batch > 0, "embed_motions: batch must be positive");
  const int F = mar.config().dims(), E = mar.config().embed;
  std::array<Embeddings, models::kMarEmbeddings> out;
  for (Embeddings& e : out) e.rows = static_cast<int>(motions.size()), e.dims = E;
  for (size_t first = 0; first < motions.size(); first += batch) {
    const int n = static_cast<int>(std::min(motions.size() - first, size_t(batch)));
    int T = 0;
    for (int b = 0; b < n; ++b) T = std::max(T, motions[first + b]->frames);
    std::vector<float> x(size_t(n) * T * F, 0.0f);
    std::vector<int> lengths(n);
    for (int b = 0; b < n; ++b) {
      const data::Motion& m = *motions[first + b];
      require(m.joints * 3 == F, "embed_motions: a motion has " + std::to_string(m.joints) + " joints, the model " +
                                     std::to_string(mar.config().joints));
      float* row = x.data() + size_t(b) * T * F;
      std::copy(m.xyz.begin(), m.xyz.end(), row);
      data::normalize(stats, row, m.frames);
      lengths[b] = m.frames;
    }
    const Tensor input = make_tensor(ctx, {n, T, F}, "embed.motion");
    upload(ctx, input, x);
    const auto e = mar.encode_motion(input, lengths);
    for (int k = 0; k < models::kMarEmbeddings; ++k) {
      const std::vector<float> v = download(ctx, e[k]);
      out[k].values.insert(out[k].values.end(), v.begin(), v.end());
    }
  }
  for (Embeddings& e : out) unit_rows(e);
  return out;
}

Embeddings embed_motions(Context& ctx, models::Recognizer& mar, const data::NormStats& stats,
                         const std::vector<const data::Motion*>& motions, models::MarEmbedding which, int batch) {
  return embed_motions_all(ctx, mar, stats, motions, batch)[which];
}

Embeddings embed_texts(Context& ctx, models::Recognizer& mar, const std::vector<std::string>& texts, int batch) {
  require(batch > 0, "embed_texts: batch must be positive");
  Embeddings out;
  out.rows = static_cast<int>(texts.size());
  out.dims = mar.config().embed;
  for (size_t first = 0; first < texts.size(); first += batch) {
    std::vector<std::vector<int32_t>> ids;
    for (size_t i = first; i < std::min(texts.size(), first + batch); ++i) {
      require(!texts[i].empty(), "embed_texts: text " + std::to_string(i) + " is empty");
      ids.push_back(mar.encode_words(texts[i]));
    }
    const std::vector<float> v = download(ctx, mar.encode_text(ids));
    out.values.insert(out.values.end(), v.begin(), v.end());
  }
  unit_rows(out);
  return out;
}

std::vector<Match> top_matches(const Embeddings& queries, int i, const Embeddings& candidates, int top) {
  require(queries.dims == candidates.dims, "top_matches: embeddings of different sizes");
  std::vector<Match> all(candidates.rows);
  for (int j = 0; j < candidates.rows; ++j) all[j] = {j, cosine(queries.row(i), candidates.row(j), queries.dims)};
  const size_t k = std::min(all.size(), size_t(std::max(top, 0)));
  std::partial_sort(all.begin(), all.begin() + k, all.end(), [](const Match& a, const Match& b) {
    return a.score > b.score || (a.score == b.score && a.index < b.index);
  });
  all.resize(k);
  return all;
}

std::vector<std::string> parse_label_list(const std::string& list) {
  std::vector<std::string> labels;
  std::stringstream s(list);
  for (std::string label; std::getline(s, label, ',');) {
    const size_t a = label.find_first_not_of(" \t"), b = label.find_last_not_of(" \t\r");
    if (a != std::string::npos) labels.push_back(label.substr(a, b - a + 1));
  }
  require(!labels.empty(), "labels: '" + list + "' names no label");
  return labels;
}

std::vector<std::string> read_label_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) fail(Status::io_error, "cannot read label file '" + path + "'");
  std::vector<std::string> labels;
  for (std::string line; std::getline(in, line);) {
    const size_t a = line.find_first_not_of(" \t"), b = line.find_last_not_of(" \t\r");
    if (a == std::string::npos || line[a] == '#') continue;
    labels.push_back(line.substr(a, b - a + 1));
  }
  require(!labels.empty(), "label file '" + path + "' names no label");
  return labels;
}

double top1_share(const std::vector<std::vector<int>>& classes, const std::function<int(int)>& predicted) {
  int hits = 0, labelled = 0;
  for (int i = 0; i < static_cast<int>(classes.size()); ++i) {
    if (classes[i].empty()) continue;
    ++labelled;
    hits += std::count(classes[i].begin(), classes[i].end(), predicted(i)) > 0;
  }
  return labelled ? double(hits) / labelled : 0.0;
}

std::vector<data::Motion> entry_motions(const data::Dataset& dataset, int max_frames) {
  std::vector<data::Motion> motions;
  for (const data::Entry& e : dataset.entries) {
    const data::Motion& clip = dataset.clips[e.clip];
    data::Motion m;
    m.joints = clip.joints;
    m.frames = std::min(e.frames, max_frames);
    m.xyz.assign(clip.at(e.start, 0), clip.at(e.start, 0) + size_t(m.frames) * m.joints * 3);
    motions.push_back(std::move(m));
  }
  return motions;
}

MarEvalReport evaluate_recognizer(Context& ctx, const MarEvalOptions& o) {
  require(o.batch >= 2, "eval recognizer: retrieval batches need at least 2 clips");
  const train::MarCheckpoint ckpt = generate::read_bundle_recognizer(o.checkpoint);
  auto mar = train::load_recognizer(ctx, ckpt, o.ema);
  const data::Dataset dataset = data::load_motion_split(o.data_dir, o.split, o.limit, o.held_out_styles);
  require(!dataset.entries.empty(), "eval recognizer: no clips in split '" + o.split + "' of '" + o.data_dir + "'");
  require(dataset.skeleton && dataset.skeleton->num_joints() == ckpt.config.joints,
          "eval recognizer: the dataset's skeleton does not match the checkpoint's model");
  const data::EntryClasses classes = o.labels.empty() ? data::default_entry_classes(o.data_dir, dataset)
                                                      : data::read_entry_classes(o.labels, dataset);
  const int max_frames = ckpt.max_frames;

  const std::vector<data::Motion> clips = entry_motions(dataset, max_frames);
  std::vector<std::string> captions;  // each entry's first
  for (const data::Entry& e : dataset.entries) {
    require(!e.captions.empty(), "eval recognizer: entry '" + e.name + "' has no caption");
    captions.push_back(e.captions.front().text);
  }
  std::vector<const data::Motion*> motions;
  for (const data::Motion& m : clips) motions.push_back(&m);
  const auto e = embed_motions_all(ctx, *mar, ckpt.stats, motions);
  const Embeddings t = embed_texts(ctx, *mar, captions);

  MarEvalReport r;
  r.clips = static_cast<int>(clips.size());
  r.labelled = classes.labelled();
  r.classes = static_cast<int>(classes.names.size());
  if (!classes.names.empty()) {
    const Embeddings l = embed_texts(ctx, *mar, classes.names);
    r.top1_fused = top1(e[models::kFused], l, classes);
    r.top1_joint = top1(e[models::kJoint], l, classes);
    for (const auto& of : classes.of_entry) r.chance_top1 += double(of.size()) / r.classes;
    r.chance_top1 /= std::max(1, r.labelled);
  }

  // Retrieval: ranks within [first, last) of a fixed random order of the clips.
  std::vector<int> order(r.clips);
  for (int i = 0; i < r.clips; ++i) order[i] = i;
  std::mt19937_64 rng(o.seed);
  for (int i = r.clips - 1; i > 0; --i) std::swap(order[i], order[rng() % uint64_t(i + 1)]);
  Embeddings m_sorted, t_sorted;
  for (Embeddings* s : {&m_sorted, &t_sorted}) s->rows = r.clips, s->dims = t.dims;
  for (int i : order) {
    m_sorted.values.insert(m_sorted.values.end(), e[models::kFused].row(i), e[models::kFused].row(i) + t.dims);
    t_sorted.values.insert(t_sorted.values.end(), t.row(i), t.row(i) + t.dims);
  }
  auto recall = [&](int first, int last, std::array<double, 5>& t2m, std::array<double, 5>& m2t) {
    for (int i = first; i < last; ++i) {
      const int rt = rank_of(t_sorted, i, m_sorted, i, first, last), rm = rank_of(m_sorted, i, t_sorted, i, first, last);
      for (size_t k = 0; k < kRecallAt.size(); ++k) {
        t2m[k] += rt < kRecallAt[k];
        m2t[k] += rm < kRecallAt[k];
      }
    }
  };
  recall(0, r.clips, r.t2m_all, r.m2t_all);
  for (int first = 0; first + o.batch <= r.clips; first += o.batch, ++r.batches)
    recall(first, first + o.batch, r.t2m_batched, r.m2t_batched);
  for (size_t k = 0; k < kRecallAt.size(); ++k) {
    r.t2m_all[k] /= r.clips;
    r.m2t_all[k] /= r.clips;
    const double n = std::max(1, r.batches * o.batch);
    r.t2m_batched[k] /= n;
    r.m2t_batched[k] /= n;
  }
  return r;
}

std::string format_report(const MarEvalReport& r, int batch) {
  std::ostringstream out;
  char line[256];
  std::snprintf(line, sizeof line, "clips %d (%d labelled), classes %d\n", r.clips, r.labelled, r.classes);
  out << line;
  if (r.classes > 0) {
    std::snprintf(line, sizeof line, "recognition top-1: J+B+M (fused) %.3f, J only %.3f (chance %.3f)\n",
                  r.top1_fused, r.top1_joint, r.chance_top1);
    out << line;
  }
  auto row = [&](const char* what, const std::array<double, 5>& v) {
    std::snprintf(line, sizeof line, "  %-26s %.3f %.3f %.3f %.3f %.3f\n", what, v[0], v[1], v[2], v[3], v[4]);
    out << line;
  };
  out << "retrieval (fused embedding, first caption)   R@1   R@2   R@3   R@5  R@10\n";
  char what[64];
  std::snprintf(what, sizeof what, "text->motion, %d batches of %d", r.batches, batch);
  row(what, r.t2m_batched);
  std::snprintf(what, sizeof what, "motion->text, %d batches of %d", r.batches, batch);
  row(what, r.m2t_batched);
  row("text->motion, whole split", r.t2m_all);
  row("motion->text, whole split", r.m2t_all);
  return out.str();
}

std::string recognition_markdown(const MarEvalReport& r) {
  char text[512];
  std::snprintf(text, sizeof text,
                "| Modality | Top-1 accuracy |\n|---|---|\n| J | %.3f |\n| J+B+M | %.3f |\n| chance | %.3f |\n"
                "\n%d clips (%d labelled), %d classes\n",
                r.top1_joint, r.top1_fused, r.chance_top1, r.clips, r.labelled, r.classes);
  return text;
}

std::string retrieval_markdown(const MarEvalReport& r, int batch) {
  std::string out =
      "| | text->motion R@1 | R@2 | R@3 | R@5 | R@10 | motion->text R@1 | R@2 | R@3 | R@5 | R@10 |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|\n";
  auto row = [&](const std::string& what, const std::array<double, 5>& t2m, const std::array<double, 5>& m2t) {
    out += "| " + what + " |";
    for (const auto* v : {&t2m, &m2t})
      for (double x : *v) {
        char cell[32];
        std::snprintf(cell, sizeof cell, " %.3f |", x);
        out += cell;
      }
    out += "\n";
  };
  row("batches of " + std::to_string(batch), r.t2m_batched, r.m2t_batched);
  row("whole split", r.t2m_all, r.m2t_all);
  char footer[160];
  std::snprintf(footer, sizeof footer, "\n%d clips, %d batches of %d; fused embedding, each clip's first caption\n",
                r.clips, r.batches, batch);
  return out + footer;
}

nlohmann::json json_report(const MarEvalReport& r, int batch) {
  return {{"clips", r.clips},
          {"labelled", r.labelled},
          {"classes", r.classes},
          {"recognition", {{"top1_fused", r.top1_fused}, {"top1_joint", r.top1_joint}, {"chance_top1", r.chance_top1}}},
          {"retrieval",
           {{"recall_at", kRecallAt},
            {"batch", batch},
            {"batches", r.batches},
            {"text_to_motion_batched", r.t2m_batched},
            {"motion_to_text_batched", r.m2t_batched},
            {"text_to_motion_all", r.t2m_all},
            {"motion_to_text_all", r.m2t_all}}}};
}

}  // namespace coamd::eval
