// Action labels from captions without an LLM (paper §3.1, appendix A.2): verb phrases are read
// from the word/POS tags of every caption (a verb lemma plus its direction, body-part and particle
// words: "walk forward", "wave left hand", "pick up"), embedded as the mean of their GloVe vectors
// (unit length), grouped by balanced k-means into K classes of equal size, each named by its most
// frequent phrase and put in a frequency group: head (top 10 % of classes by clip count), medium
// (next 30 %), tail (the rest).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <unordered_set>
#include <vector>

#include "data/glove.h"

namespace coamd::data {

struct TaggedWord {
  std::string word, pos;
};

// "walk/VERB" -> {walk, VERB} (split at the last '/'); Status::format_error naming `where` and
// the token when a token has no '/'.
std::vector<TaggedWord> split_tagged(const std::vector<std::string>& tokens, const std::string& where);

// The verb phrases of one tagged caption, in order. A phrase is a VERB (not an auxiliary-like
// verb such as be / start / continue) followed by up to three of its direction, body-part and
// particle words, read up to the next verb, conjunction ("or" only before a verb), "then" or
// subordinating word.
std::vector<std::string> extract_phrases(const std::vector<TaggedWord>& words);

// Whether a class name covers a label's key phrase: the same verb, and every word of the key.
bool phrase_matches(const std::string& class_name, const std::string& key);

// The captions of one clip: its tagged lines, in file order.
struct ClipCaptions {
  std::string id;
  std::vector<std::vector<TaggedWord>> lines;
};

// Every clip of <dir>/all.txt (else every texts/*.txt, sorted) with its caption lines.
// Malformed lines are skipped, listed in `skipped` and reported by the bad-data policy
// (dataset.h: a warning, or an error when strict).
std::vector<ClipCaptions> read_dataset_captions(const std::string& dir, std::vector<std::string>& skipped);

// Every word of every phrase the clips' captions yield (to read only those GloVe vectors).
std::unordered_set<std::string> phrase_words(const std::vector<ClipCaptions>& clips);

struct LabelOptions {
  int classes = 400;
  uint64_t seed = 0;
  int max_iterations = 50;
};

struct ActionClass {
  std::string name;                  // its most frequent phrase
  std::vector<std::string> phrases;  // its member phrases, most frequent first
  int frequency = 0;                 // clips with the class
  std::string group;                 // "head", "medium" or "tail"
};

struct ClipLabels {
  std::string id;
  std::vector<int> labels;                           // classes of the clip (union of its lines)
  std::vector<std::vector<int>> line_labels;         // per caption line
  std::vector<std::vector<std::string>> line_phrases;  // per caption line, the phrases found
};

struct ActionLabelSet {
  std::vector<ActionClass> classes;  // by decreasing frequency: class id = index
  std::vector<ClipLabels> clips;
  int phrases = 0;                   // distinct phrases clustered
  std::vector<std::string> unembedded;  // phrases with no GloVe word, left out
};

// Status::invalid_argument when there are fewer distinct embeddable phrases than classes.
ActionLabelSet build_action_labels(const std::vector<ClipCaptions>& clips, const Glove& glove,
                                   const LabelOptions& options);

// The label file: {"classes": [{id, name, size, frequency, group, phrases}], "clips": {id:
// {"labels": [...], "annotations": [{"label": [...], "processed_label_text": [...]}]}}, ...}.
std::string action_labels_json(const ActionLabelSet& set, const LabelOptions& options);

// Agreement of extracted labels with ground-truth action names per clip. A ground-truth action a
// (key phrase key(a)) is found in a clip when one of the clip's classes has a name that
// phrase_matches key(a); a predicted class is right when its name matches one of the clip's keys.
struct LabelAgreement {
  int clips = 0;               // clips with ground truth and labels
  int64_t truth = 0, predicted = 0;
  double recall = 0;           // found ground-truth actions / all ground-truth actions
  double precision = 0;        // right predicted classes / all predicted classes
  double phrase_recall = 0;    // as recall, over the extracted phrases before clustering
};
LabelAgreement label_agreement(const ActionLabelSet& set,
                               const std::map<std::string, std::vector<std::string>>& truth,
                               const std::function<std::string(const std::string&)>& key);

}  // namespace coamd::data
