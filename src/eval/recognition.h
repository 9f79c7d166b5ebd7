// Using a trained recognizer (issue 9): embeddings of motions and texts, zero-shot recognition
// against any label texts, text <-> motion retrieval, and the evaluation of recognition top-1 and
// retrieval R@k on a split (paper tables 3 and 5).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "data/dataset.h"
#include "data/motion.h"
#include "models/recognizer.h"
#include "train/mar_checkpoint.h"

namespace coamd::eval {

// Fewest frames a motion must have (the motion stream differences consecutive frames), and the
// most a user's motion may have: HumanML3D's and the generator's longest (10 s at 20 fps), or the
// training crop when that was longer (recognizer_max_frames).
constexpr int kMinFrames = 2;
constexpr int kMaxFrames = 196;
int recognizer_max_frames(const train::MarCheckpoint& checkpoint);

// A motion file: .npy of (T, J, 3) or (T, J*3) joint positions in metres (the HumanML3D layout,
// canonical frame), or .bvh with a joint map (data/bvh.h; imported at 20 fps, canonicalised).
// Status::invalid_argument / format_error naming the file for a non-finite value, another joint
// count than `joints`, or fewer than kMinFrames or more than max_frames frames.
data::Motion read_motion_file(const std::string& path, int joints, int max_frames,
                              const std::string& joint_map = "");

// Status::invalid_argument naming `what` unless the motion has `joints` joints, kMinFrames to
// max_frames frames and finite values: what read_motion_file checks of a file.
void check_recognizer_motion(const data::Motion& motion, int joints, int max_frames, const std::string& what);

// Row-major [n, E] embeddings of unit length.
struct Embeddings {
  int rows = 0, dims = 0;
  std::vector<float> values;
  const float* row(int i) const { return values.data() + size_t(i) * dims; }
};

// The embedding `which` of motions (joint positions, normalised with `stats` here), encoded in
// batches of `batch` padded to their longest member.
Embeddings embed_motions(Context& ctx, models::Recognizer& mar, const data::NormStats& stats,
                         const std::vector<const data::Motion*>& motions, models::MarEmbedding which,
                         int batch = 32);
// All four embeddings (fused, joint, bone, motion) at once.
std::array<Embeddings, models::kMarEmbeddings> embed_motions_all(Context& ctx, models::Recognizer& mar,
                                                                 const data::NormStats& stats,
                                                                 const std::vector<const data::Motion*>& motions,
                                                                 int batch = 32);
// Texts (captions or label texts); an empty one is Status::invalid_argument naming it.
Embeddings embed_texts(Context& ctx, models::Recognizer& mar, const std::vector<std::string>& texts,
                       int batch = 256);

// Top-1 over rows with classes (a multi-label row is a hit on any of them; rows without one are
// left out): the share whose predicted(i) is one of classes[i].
double top1_share(const std::vector<std::vector<int>>& classes, const std::function<int(int)>& predicted);

// Every entry of a dataset from its start, at most max_frames long (what the recognizer reads).
std::vector<data::Motion> entry_motions(const data::Dataset& dataset, int max_frames);

struct Match {
  int index = 0;
  float score = 0;  // cosine similarity
};
// The `top` rows of `candidates` most similar to row `i` of `queries`, best first.
std::vector<Match> top_matches(const Embeddings& queries, int i, const Embeddings& candidates, int top);

// Zero-shot recognition (`coamd recognize`, the C API): the `top` of `labels` (empty: the
// checkpoint's training classes) whose text embeddings are most similar to the motion's fused one,
// best first (indices into those labels). The motion is checked as read_motion_file checks it.
std::vector<Match> recognize(Context& ctx, models::Recognizer& mar, const train::MarCheckpoint& checkpoint,
                             const data::Motion& motion, const std::vector<std::string>& labels, int top);

// Text -> motion retrieval (`coamd retrieve --text`, the C API): the `top` of `motions` whose fused
// embeddings are most similar to the text's, best first (indices into `motions`). Each motion is
// checked as read_motion_file checks a file, named by its index.
std::vector<Match> retrieve_motions(Context& ctx, models::Recognizer& mar, const train::MarCheckpoint& checkpoint,
                                    const std::string& text, const std::vector<const data::Motion*>& motions,
                                    int top);

// Label texts: a comma-separated list, or a file with one label per line (blank lines and '#'
// comments skipped). Status::io_error naming a missing file; invalid_argument when none is left.
std::vector<std::string> parse_label_list(const std::string& list);
std::vector<std::string> read_label_file(const std::string& path);

struct MarEvalOptions {
  std::string data_dir, checkpoint;  // checkpoint "": the default model's recognizer
  std::string split = "test";
  int limit = 0;
  std::vector<std::string> held_out_styles;  // Bandai-2: the leave-styles-out split
  std::string labels;  // class file (data/class_labels.h); empty: the directory's default
  int batch = 32;      // retrieval batches
  uint64_t seed = 0;   // which clips share a retrieval batch
  bool ema = true;
};

inline const std::array<int, 5> kRecallAt = {1, 2, 3, 5, 10};

struct MarEvalReport {
  int clips = 0, labelled = 0, classes = 0;
  double top1_fused = 0, top1_joint = 0;  // recognition, J+B+M (fused) and J only
  double chance_top1 = 0;                 // of a uniform guess: mean over clips of |classes| / C
  // Retrieval with the fused embedding and each clip's first caption; text->motion, motion->text.
  std::array<double, 5> t2m_batched{}, m2t_batched{};  // in batches of `batch` (full ones only)
  std::array<double, 5> t2m_all{}, m2t_all{};          // over the whole split
  int batches = 0;
};

MarEvalReport evaluate_recognizer(Context& ctx, const MarEvalOptions& options);
std::string format_report(const MarEvalReport& report, int batch);
// `coamd eval recognition` (paper table 3 without its many/medium/few-shot columns): top-1 of the
// fused (J+B+M) and the joint-only embedding, with chance, as a Markdown table.
std::string recognition_markdown(const MarEvalReport& report);
// `coamd eval retrieval` (paper table 5): R@1/2/3/5/10 text->motion and motion->text in batches of
// `batch` and over the whole split, as a Markdown table.
std::string retrieval_markdown(const MarEvalReport& report, int batch);
// Every number of the report, for --json.
nlohmann::json json_report(const MarEvalReport& report, int batch);

}  // namespace coamd::eval
