// Captions of procedural clips in the HumanML3D text format: sentences built from per-action
// templates with synonyms, subjects, tenses and connectors, each word tagged with a spaCy-style POS
// and, as HumanML3D does, written as its lemma for VERB and NOUN.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "data/animator.h"
#include "data/dataset.h"

namespace coamd::data {

// `count` captions for the actions of one clip, drawn from `seed` alone. Tokens are "word/POS"
// (punctuation dropped); POS tags: VERB, NOUN, ADP, DET, ADJ, ADV, PRON, CCONJ, AUX, NUM, SCONJ, INTJ.
std::vector<Caption> make_captions(const std::vector<ActionInstance>& actions, uint64_t seed,
                                   int count = 3);

// Verb forms used by the templates: "walks" / "walking" from "walk".
std::string third_person(const std::string& verb);
std::string present_participle(const std::string& verb);

}  // namespace coamd::data
