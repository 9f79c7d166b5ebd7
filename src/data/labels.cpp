#include "data/labels.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "data/humanml3d.h"
#include "data/kmeans.h"
#include "io/atomic_file.h"
#include "runtime/error.h"

namespace coamd::data {
namespace {

// Verbs that carry no action of their own ("is walking", "starts to run", "continues walking").
const std::set<std::string>& light_verbs() {
  static const std::set<std::string> verbs = {"be", "is", "are", "was", "were", "seem", "appear", "start",
                                              "begin", "continue", "keep", "proceed", "try", "have", "let",
                                              "make", "use", "do", "get", "want", "stay"};
  return verbs;
}

// The words a phrase keeps after its verb, each with its canonical spelling.
const std::map<std::string, std::string>& modifiers() {
  static const std::map<std::string, std::string> words = {
      {"forward", "forward"}, {"forwards", "forward"}, {"backward", "backward"}, {"backwards", "backward"},
      {"back", "back"}, {"ahead", "ahead"}, {"sideways", "sideways"}, {"sideway", "sideways"},
      {"side", "side"}, {"left", "left"}, {"right", "right"}, {"around", "around"}, {"up", "up"},
      {"down", "down"}, {"out", "out"}, {"over", "over"}, {"off", "off"}, {"away", "away"},
      {"clockwise", "clockwise"}, {"counterclockwise", "counterclockwise"},
      {"anticlockwise", "counterclockwise"}, {"diagonal", "diagonal"}, {"diagonally", "diagonal"},
      {"circle", "circle"}, {"place", "place"}, {"both", "both"}, {"hand", "hand"}, {"hands", "hand"},
      {"arm", "arm"}, {"arms", "arm"}, {"leg", "leg"}, {"legs", "leg"}, {"foot", "foot"},
      {"feet", "foot"}, {"knee", "knee"}, {"knees", "knee"}, {"head", "head"}, {"body", "body"},
      {"shoulder", "shoulder"}, {"shoulders", "shoulder"}, {"hip", "hip"}, {"hips", "hip"},
      {"torso", "torso"}, {"elbow", "elbow"}, {"wrist", "wrist"}, {"toe", "toe"}, {"toes", "toe"},
  };
  return words;
}

// Whether words[j] ends a verb's phrase: what follows belongs to another clause. "or" between
// objects ("kicks something or someone with his left leg") does not end it.
bool ends_phrase(const std::vector<TaggedWord>& words, size_t j) {
  static const std::set<std::string> stops = {"then", "before", "after", "while", "until", "as", "when", "and"};
  const TaggedWord& w = words[j];
  if (w.word == "or") return j + 1 == words.size() || words[j + 1].pos == "VERB";
  return w.pos == "VERB" || w.pos == "CCONJ" || w.pos == "SCONJ" || w.pos == "PUNCT" || stops.count(w.word);
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::vector<std::string> words_of(const std::string& phrase) {
  std::istringstream in(phrase);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

}  // namespace

std::vector<TaggedWord> split_tagged(const std::vector<std::string>& tokens, const std::string& where) {
  std::vector<TaggedWord> out;
  for (const auto& t : tokens) {
    const size_t slash = t.rfind('/');
    if (slash == std::string::npos || slash == 0 || slash + 1 == t.size())
      fail(Status::format_error, where + ": token '" + t + "' is not word/POS");
    // Phrases are compared word by word after splitting at white space, so a word holding some
    // (a tab inside a token) would not even match itself.
    if (std::any_of(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(slash),
                    [](unsigned char c) { return std::isspace(c); }))
      fail(Status::format_error, where + ": token '" + t + "' has white space in its word");
    out.push_back({lower(t.substr(0, slash)), t.substr(slash + 1)});
  }
  return out;
}

std::vector<std::string> extract_phrases(const std::vector<TaggedWord>& words) {
  std::vector<std::string> phrases;
  for (size_t i = 0; i < words.size(); ++i) {
    if (words[i].pos != "VERB" || light_verbs().count(words[i].word)) continue;
    std::string phrase = words[i].word;
    std::vector<std::string> kept;
    for (size_t j = i + 1; j < words.size() && kept.size() < 3 && !ends_phrase(words, j); ++j) {
      const auto it = modifiers().find(words[j].word);
      if (it != modifiers().end() && std::find(kept.begin(), kept.end(), it->second) == kept.end())
        kept.push_back(it->second);
    }
    for (const auto& k : kept) phrase += " " + k;
    phrases.push_back(phrase);
  }
  return phrases;
}

bool phrase_matches(const std::string& class_name, const std::string& key) {
  const auto name = words_of(class_name), want = words_of(key);
  if (name.empty() || want.empty() || name[0] != want[0]) return false;
  for (const auto& w : want)
    if (std::find(name.begin(), name.end(), w) == name.end()) return false;
  return true;
}

std::vector<ClipCaptions> read_dataset_captions(const std::string& dir, std::vector<std::string>& skipped) {
  std::vector<std::string> ids;
  if (std::filesystem::exists(dir + "/all.txt")) {
    ids = read_split(dir, "all");
  } else {
    std::error_code error;
    for (const auto& e : std::filesystem::directory_iterator(dir + "/texts", error))
      if (e.path().extension() == ".txt") ids.push_back(e.path().stem().string());
    if (error) fail(Status::io_error, "cannot list " + dir + "/texts: " + error.message());
    std::sort(ids.begin(), ids.end());
  }
  std::vector<ClipCaptions> clips;
  for (const auto& id : ids) {
    const std::string path = dir + "/texts/" + id + ".txt";
    std::string text;
    try {
      text = io::read_file(path);
    } catch (const Error& e) {
      skipped.push_back(path + ": " + e.what());
      continue;
    }
    ClipCaptions clip{id, {}};
    for (const auto& c : parse_captions(text, path, skipped)) {
      try {
        clip.lines.push_back(split_tagged(c.caption.tokens, path + ":" + std::to_string(c.line)));
      } catch (const Error& e) {
        skipped.push_back(e.what());
      }
    }
    clips.push_back(std::move(clip));
  }
  report_bad_data({static_cast<int>(ids.size()), 0, skipped}, "captions of '" + dir + "'");
  return clips;
}

std::unordered_set<std::string> phrase_words(const std::vector<ClipCaptions>& clips) {
  std::unordered_set<std::string> words;
  for (const auto& clip : clips)
    for (const auto& line : clip.lines)
      for (const auto& p : extract_phrases(line))
        for (const auto& w : words_of(p)) words.insert(w);
  return words;
}

ActionLabelSet build_action_labels(const std::vector<ClipCaptions>& clips, const Glove& glove,
                                   const LabelOptions& options) {
  require(options.classes >= 1, "labels: --classes must be at least 1");
  ActionLabelSet set;
  std::map<std::string, int> count;
  for (auto& clip : clips) {
    ClipLabels out{clip.id, {}, {}, {}};
    for (const auto& line : clip.lines) {
      out.line_phrases.push_back(extract_phrases(line));
      for (const auto& p : out.line_phrases.back()) ++count[p];
    }
    set.clips.push_back(std::move(out));
  }

  // Embed every distinct phrase: the unit-length mean of its words' vectors.
  std::vector<std::string> phrases;
  std::vector<float> points;
  std::vector<double> mean(glove.dim);
  for (const auto& [phrase, n] : count) {
    std::fill(mean.begin(), mean.end(), 0.0);
    int found = 0;
    for (const auto& w : words_of(phrase))
      if (const float* v = glove.find(w)) {
        for (int c = 0; c < glove.dim; ++c) mean[c] += v[c];
        ++found;
      }
    double norm = 0;
    for (double m : mean) norm += m * m;
    if (!found || norm == 0) {
      set.unembedded.push_back(phrase);
      continue;
    }
    phrases.push_back(phrase);
    for (double m : mean) points.push_back(static_cast<float>(m / std::sqrt(norm)));
  }
  const int n = static_cast<int>(phrases.size()), k = options.classes;
  require(n >= k, "labels: only " + std::to_string(n) + " distinct phrases with GloVe vectors for " +
                      std::to_string(k) + " classes");
  set.phrases = n;
  const BalancedKMeans km = balanced_kmeans(points, n, glove.dim, k, options.seed, options.max_iterations);

  // Clusters -> classes: members by frequency, named after the most frequent.
  std::map<std::string, int> cluster_of;
  std::vector<std::vector<std::string>> members(k);
  for (int i = 0; i < n; ++i) {
    cluster_of[phrases[i]] = km.assignment[i];
    members[km.assignment[i]].push_back(phrases[i]);
  }
  for (auto& m : members)
    std::stable_sort(m.begin(), m.end(), [&](const std::string& a, const std::string& b) { return count[a] > count[b]; });
  std::vector<int> frequency(k, 0);
  for (auto& clip : set.clips) {
    std::set<int> all;
    for (const auto& line : clip.line_phrases) {
      std::vector<int> labels;
      for (const auto& p : line) {
        const auto it = cluster_of.find(p);
        if (it != cluster_of.end() && std::find(labels.begin(), labels.end(), it->second) == labels.end())
          labels.push_back(it->second);
      }
      all.insert(labels.begin(), labels.end());
      clip.line_labels.push_back(std::move(labels));
    }
    for (int c : all) ++frequency[c];
    clip.labels.assign(all.begin(), all.end());
  }
  std::vector<int> order(k);
  for (int c = 0; c < k; ++c) order[c] = c;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return frequency[a] != frequency[b] ? frequency[a] > frequency[b] : members[a][0] < members[b][0];
  });
  std::vector<int> new_id(k);
  const int head = std::max(1, static_cast<int>(std::lround(0.1 * k)));
  const int medium = static_cast<int>(std::lround(0.3 * k));
  for (int r = 0; r < k; ++r) {
    const int c = order[r];
    new_id[c] = r;
    set.classes.push_back({members[c][0], members[c], frequency[c], r < head ? "head" : r < head + medium ? "medium" : "tail"});
  }
  for (auto& clip : set.clips) {
    for (auto& line : clip.line_labels)
      for (int& c : line) c = new_id[c];
    for (int& c : clip.labels) c = new_id[c];
    std::sort(clip.labels.begin(), clip.labels.end());
  }
  return set;
}

std::string action_labels_json(const ActionLabelSet& set, const LabelOptions& options) {
  using json = nlohmann::ordered_json;
  json classes = json::array();
  for (size_t c = 0; c < set.classes.size(); ++c) {
    const auto& a = set.classes[c];
    classes.push_back({{"id", c}, {"name", a.name}, {"size", a.phrases.size()}, {"frequency", a.frequency},
                       {"group", a.group}, {"phrases", a.phrases}});
  }
  json clips = json::object();
  for (const auto& clip : set.clips) {
    json annotations = json::array();
    for (size_t l = 0; l < clip.line_labels.size(); ++l)
      annotations.push_back({{"label", clip.line_labels[l]}, {"processed_label_text", clip.line_phrases[l]}});
    clips[clip.id] = {{"labels", clip.labels}, {"annotations", annotations}};
  }
  json out = {{"classes", classes}, {"clips", clips},
              {"phrases", set.phrases}, {"unembedded", set.unembedded},
              {"seed", options.seed}};
  try {
    return out.dump(1) + "\n";
  } catch (const nlohmann::json::exception& e) {  // a clip id or phrase that is not UTF-8
    fail(Status::format_error, std::string("labels: cannot write the label file: ") + e.what());
  }
}

LabelAgreement label_agreement(const ActionLabelSet& set,
                               const std::map<std::string, std::vector<std::string>>& truth,
                               const std::function<std::string(const std::string&)>& key) {
  LabelAgreement a;
  int64_t found = 0, right = 0, phrase_found = 0;
  for (const auto& clip : set.clips) {
    const auto it = truth.find(clip.id);
    if (it == truth.end()) continue;
    ++a.clips;
    std::vector<std::string> keys;
    for (const auto& label : it->second) keys.push_back(key(label));
    for (const auto& k : keys) {
      ++a.truth;
      bool hit = false, phrase_hit = false;
      for (int c : clip.labels) hit = hit || phrase_matches(set.classes[c].name, k);
      for (const auto& line : clip.line_phrases)
        for (const auto& p : line) phrase_hit = phrase_hit || phrase_matches(p, k);
      found += hit;
      phrase_found += phrase_hit;
    }
    for (int c : clip.labels) {
      ++a.predicted;
      bool ok = false;
      for (const auto& k : keys) ok = ok || phrase_matches(set.classes[c].name, k);
      right += ok;
    }
  }
  a.recall = a.truth ? static_cast<double>(found) / a.truth : 0;
  a.phrase_recall = a.truth ? static_cast<double>(phrase_found) / a.truth : 0;
  a.precision = a.predicted ? static_cast<double>(right) / a.predicted : 0;
  return a;
}

}  // namespace coamd::data
