#include "data/captions.h"

#include <random>
#include <set>
#include <sstream>

#include "runtime/error.h"

namespace coamd::data {
namespace {

// Template language, one fragment per string, tokens separated by spaces:
//   *walk          a verb lemma, conjugated to the clause's form (walks / walking)
//   hands=hand/NOUN  a word with its lemma and POS;  forward/ADV  a word that is its own lemma
//   {side}/ADV     the action's side word (left / right) with the given POS
//   {hand} {leg}   "<possessive> left hand" / "both hands", "<possessive> right leg"
//   {poss}         the subject's possessive;  {manner}  an adverb from the action's speed, or nothing
//   {times}        "repeatedly" / "a few times" / nothing (actions that always repeat: punch, clap)
const std::vector<std::string>& templates(SynthAction kind) {
  static const std::vector<std::vector<std::string>> table = {
      /* walk_forward */ {"*walk forward/ADV", "*walk forward/ADV {manner}", "*stroll forward/ADV",
                          "*move forward/ADV", "*walk straight/ADV forward/ADV", "*walk ahead/ADV",
                          "*walk forward/ADV a/DET few/ADJ steps=step/NOUN"},
      /* walk_backward */ {"*walk backward/ADV", "*walk backwards=backwards/ADV", "*move backward/ADV",
                           "*walk backward/ADV {manner}", "*back up/ADP", "*walk backwards=backwards/ADV slowly/ADV"},
      /* walk_sideways */ {"*walk sideways/ADV to/ADP the/DET {side}/NOUN", "*walk sideways/ADV",
                           "*move sideways/ADV to/ADP the/DET {side}/NOUN", "*shuffle sideways/ADV",
                           "*walk sideways/ADV {manner}"},
      /* walk_circle */ {"*walk in/ADP a/DET circle/NOUN", "*walk around/ADP in/ADP a/DET circle/NOUN",
                         "*walk in/ADP a/DET small/ADJ circle/NOUN", "*walk in/ADP a/DET circle/NOUN to/ADP the/DET {side}/NOUN",
                         "*walk in/ADP a/DET circular/ADJ path/NOUN"},
      /* turn */ {"*turn {side}/ADV", "*turn to/ADP the/DET {side}/NOUN", "*turn {side}/ADV while/SCONJ *walk",
                  "*turn around/ADV to/ADP the/DET {side}/NOUN", "*walk forward/ADV and/CCONJ *turn {side}/ADV"},
      /* jog */ {"*jog", "*jog", "*jog forward/ADV", "*jog {manner}", "*jog ahead/ADV"},
      /* run */ {"*run", "*run", "*run forward/ADV", "*run fast/ADV", "*sprint forward/ADV", "*run {manner}"},
      /* jump */ {"*jump", "*jump in/ADP place/NOUN", "*jump up/ADP", "*jump up/ADP and/CCONJ down/ADV",
                  "*leap up/ADP"},
      /* jump_forward */ {"*jump forward/ADV", "*leap forward/ADV", "*jump ahead/ADV", "*jump forward/ADV with/ADP both/DET feet=foot/NOUN"},
      /* hop */ {"*hop on/ADP {leg}", "*hop on/ADP one/NUM leg/NOUN", "*hop on/ADP one/NUM foot/NOUN",
                 "*hop on/ADP {poss} {side}/ADJ foot/NOUN", "*hop"},
      /* squat */ {"*squat", "*squat down/ADP", "*squat down/ADP and/CCONJ up/ADV", "*crouch down/ADP", "*squat down/ADP low/ADV"},
      /* sit_stand */ {"*sit down/ADP and/CCONJ then/ADV *stand up/ADP", "*sit down/ADP and/CCONJ *stand back/ADV up/ADP",
                       "*sit down/ADP on/ADP something/PRON and/CCONJ *stand up/ADP again/ADV"},
      /* kick */ {"*kick with/ADP {leg}", "*kick {leg}", "*kick", "*kick forward/ADV with/ADP {leg}",
                  "*kick {poss} {side}/ADJ leg/NOUN out/ADP"},
      /* punch */ {"*punch with/ADP {hand}", "*punch forward/ADV", "*punch the/DET air/NOUN {times}",
                   "*punch forward/ADV with/ADP {hand}", "*punch {times}"},
      /* wave */ {"*wave {hand}", "*wave with/ADP {hand}", "*wave {hand} in/ADP the/DET air/NOUN",
                  "*wave hello/INTJ with/ADP {hand}", "*wave {hand} above/ADP {poss} head/NOUN"},
      /* raise */ {"*raise {hand}", "*raise {hand} up/ADP", "*lift {hand}", "*raise {hand} and/CCONJ *lower it/PRON",
                   "*raise {hand} slowly/ADV"},
      /* clap */ {"*clap", "*clap {poss} hands=hand/NOUN", "*clap {times}", "*clap {poss} hands=hand/NOUN together/ADV",
                  "*applaud"},
      /* bow */ {"*bow", "*bow down/ADP", "*bow forward/ADV", "*bend forward/ADV at/ADP the/DET waist/NOUN", "*bow {manner}"},
      /* spin */ {"*spin around/ADP", "*spin", "*spin in/ADP a/DET circle/NOUN", "*twirl around/ADP", "*spin around/ADP once/ADV"},
      /* side_step */ {"*step to/ADP the/DET {side}/NOUN", "*step to/ADP the/DET side/NOUN", "*sidestep to/ADP the/DET {side}/NOUN",
                       "*step sideways/ADV", "*step to/ADP the/DET {side}/NOUN and/CCONJ *stop"},
      /* stretch */ {"*stretch {poss} arms=arm/NOUN", "*stretch {poss} arms=arm/NOUN out/ADP", "*stretch",
                     "*stretch {poss} arms=arm/NOUN above/ADP {poss} head/NOUN", "*reach {poss} arms=arm/NOUN up/ADP"},
      /* pick_up */ {"*pick something/PRON up/ADP", "*pick up/ADP an/DET object/NOUN", "*bend down/ADP and/CCONJ *pick up/ADP something/PRON",
                     "*pick something/PRON up/ADP from/ADP the/DET ground/NOUN", "*pick up/ADP something/PRON"},
      /* throw */ {"*throw something/PRON", "*throw a/DET ball/NOUN", "*throw something/PRON with/ADP {hand}", "*toss something/PRON",
                   "*throw a/DET ball/NOUN forward/ADV"},
  };
  return table.at(static_cast<size_t>(kind));
}

// A word as printed and as tagged ("walks" -> "walk/VERB").
struct Word {
  std::string surface, word, pos;
};

struct Subject {
  std::vector<Word> words;
  std::string possessive;
};

const std::vector<Subject>& subjects() {
  static const std::vector<Subject> list = {
      {{{"a", "a", "DET"}, {"person", "person", "NOUN"}}, "their"},
      {{{"a", "a", "DET"}, {"person", "person", "NOUN"}}, "his"},
      {{{"the", "the", "DET"}, {"person", "person", "NOUN"}}, "their"},
      {{{"someone", "someone", "PRON"}}, "their"},
      {{{"a", "a", "DET"}, {"man", "man", "NOUN"}}, "his"},
      {{{"the", "the", "DET"}, {"man", "man", "NOUN"}}, "his"},
      {{{"a", "a", "DET"}, {"woman", "woman", "NOUN"}}, "her"},
      {{{"a", "a", "DET"}, {"figure", "figure", "NOUN"}}, "its"},
  };
  return list;
}

const std::set<std::string>& doubled_final() {
  static const std::set<std::string> verbs = {"jog", "run", "sit", "hop", "clap", "spin", "step", "get",
                                              "put", "stop", "trot", "skip", "drop"};
  return verbs;
}

class Builder {
 public:
  Builder(const ActionInstance& action, const Subject& subject, bool progressive, std::mt19937_64& rng)
      : action_(action), subject_(subject), progressive_(progressive), rng_(rng) {}

  // Appends one fragment, its verbs finite ("walks") or, progressive, as participles ("walking").
  void fragment(const std::string& text, std::vector<Word>& out) {
    std::istringstream in(text);
    std::string token;
    while (in >> token) expand(token, out);
  }

 private:
  int pick(int n) { return std::uniform_int_distribution<int>(0, n - 1)(rng_); }

  void expand(const std::string& token, std::vector<Word>& out) {
    const std::string side = side_name(action_.side);
    if (token[0] == '*') {
      const std::string verb = token.substr(1);
      const bool ing = progressive_ || (!out.empty() && out.back().surface == "while");
      out.push_back({ing ? present_participle(verb) : third_person(verb), verb, "VERB"});
      return;
    }
    if (token == "{poss}") {
      out.push_back({subject_.possessive, subject_.possessive, "DET"});
      return;
    }
    if (token == "{hand}" || token == "{leg}") {
      const bool hand = token == "{hand}";
      if (action_.side == Side::both) {
        out.push_back({"both", "both", "DET"});
        const std::string noun = hand ? (pick(4) ? "hand" : "arm") : "leg";
        out.push_back({noun + "s", noun, "NOUN"});
        return;
      }
      const std::string det = pick(3) ? subject_.possessive : "the";
      out.push_back({det, det, "DET"});
      out.push_back({side, side, "ADJ"});
      const std::string noun = hand ? (pick(4) ? "hand" : "arm") : (pick(3) ? "leg" : "foot");
      out.push_back({noun, noun, "NOUN"});
      return;
    }
    if (token == "{manner}") {
      const double speed = action_.vary[0];
      if (speed < 0.3) out.push_back({"slowly", "slowly", "ADV"});
      if (speed > 0.7) {
        const std::string fast = pick(2) ? "quickly" : "briskly";
        out.push_back({fast, fast, "ADV"});
      }
      return;
    }
    if (token == "{times}") {
      const int choice = pick(3);
      if (choice == 0) {
        out.push_back({"repeatedly", "repeatedly", "ADV"});
      } else if (choice == 1) {
        out.push_back({"a", "a", "DET"});
        out.push_back({"few", "few", "ADJ"});
        out.push_back({"times", "time", "NOUN"});
      }
      return;
    }
    const size_t slash = token.rfind('/');
    if (slash == std::string::npos) fail(Status::internal, "caption template token without a POS: " + token);
    std::string word = token.substr(0, slash);
    const std::string pos = token.substr(slash + 1);
    if (word == "{side}") word = side;
    const size_t eq = word.find('=');
    if (eq != std::string::npos) {
      out.push_back({word.substr(0, eq), word.substr(eq + 1), pos});
    } else {
      out.push_back({word, word, pos});
    }
  }

  const ActionInstance& action_;
  const Subject& subject_;
  bool progressive_;
  std::mt19937_64& rng_;
};

Caption sentence(const std::vector<ActionInstance>& actions, std::mt19937_64& rng) {
  auto pick = [&](size_t n) { return std::uniform_int_distribution<size_t>(0, n - 1)(rng); };
  const Subject& subject = subjects()[pick(subjects().size())];
  const bool progressive = pick(4) == 0;
  std::vector<Word> words;
  for (const auto& w : subject.words) words.push_back(w);
  if (progressive) words.push_back({"is", "is", "AUX"});
  std::vector<size_t> comma_after;
  for (size_t i = 0; i < actions.size(); ++i) {
    bool ing = progressive;
    if (i > 0) {
      switch (pick(5)) {
        case 0: comma_after.push_back(words.size() - 1); words.push_back({"then", "then", "ADV"}); break;
        case 1: words.push_back({"and", "and", "CCONJ"}); words.push_back({"then", "then", "ADV"}); break;
        case 2: words.push_back({"and", "and", "CCONJ"}); break;
        case 3: words.push_back({"before", "before", "ADP"}); ing = true; break;
        default:
          words.push_back({"and", "and", "CCONJ"});
          words.push_back({"after", "after", "ADP"});
          words.push_back({"that", "that", "PRON"});
          comma_after.push_back(words.size() - 1);
      }
    }
    const auto& list = templates(actions[i].kind);
    Builder(actions[i], subject, ing, rng).fragment(list[pick(list.size())], words);
  }
  Caption caption;
  for (size_t i = 0; i < words.size(); ++i) {
    if (i) caption.text += ' ';
    caption.text += words[i].surface;
    for (size_t c : comma_after)
      if (c == i) caption.text += ',';
    caption.tokens.push_back(words[i].word + "/" + words[i].pos);
  }
  if (pick(3)) caption.text += '.';
  return caption;
}

}  // namespace

std::string third_person(const std::string& verb) {
  const auto ends = [&](const std::string& s) {
    return verb.size() >= s.size() && verb.compare(verb.size() - s.size(), s.size(), s) == 0;
  };
  if (ends("s") || ends("sh") || ends("ch") || ends("x") || ends("z") || ends("o")) return verb + "es";
  if (ends("y") && verb.size() > 1 && std::string("aeiou").find(verb[verb.size() - 2]) == std::string::npos)
    return verb.substr(0, verb.size() - 1) + "ies";
  return verb + "s";
}

std::string present_participle(const std::string& verb) {
  if (doubled_final().count(verb)) return verb + verb.back() + "ing";
  if (verb.size() > 2 && verb.back() == 'e' && verb[verb.size() - 2] != 'e')
    return verb.substr(0, verb.size() - 1) + "ing";
  return verb + "ing";
}

std::vector<Caption> make_captions(const std::vector<ActionInstance>& actions, uint64_t seed, int count) {
  require(!actions.empty(), "make_captions: a clip needs at least one action");
  std::mt19937_64 rng(seed);
  std::vector<Caption> out;
  std::set<std::string> seen;
  // Draw until the captions differ (a few tries; a one-template action may repeat).
  for (int tries = 0; static_cast<int>(out.size()) < count && tries < 20 * count; ++tries) {
    Caption c = sentence(actions, rng);
    if (seen.insert(c.text).second || tries >= 10 * count) out.push_back(std::move(c));
  }
  return out;
}

}  // namespace coamd::data
