// One loader for every trainer and evaluator: the entries of a split of a dataset directory,
// whichever of the supported layouts it holds.
#pragma once

#include <string>
#include <vector>

#include "data/dataset.h"

namespace coamd::data {

// A directory with index.tsv and joints.npy is the Bandai-2 dataset (data/bandai.h: its fixed
// stratified split, or with held-out styles the leave-styles-out split), any other the HumanML3D
// layout (data/humanml3d.h; held-out styles are Status::invalid_argument there). limit > 0: only
// the first `limit` ids (HumanML3D) or entries (Bandai-2) of the split.
bool is_bandai_dir(const std::string& dir);
Dataset load_motion_split(const std::string& dir, const std::string& split, int limit,
                          const std::vector<std::string>& held_out_styles = {});

}  // namespace coamd::data
