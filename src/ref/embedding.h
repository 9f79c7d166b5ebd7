#pragma once

#include <cstdint>
#include <vector>

#include "ref/ref.h"

namespace coamd::ref {

// Rows of table picked by ids (all in range).
Mat embedding_forward(const Mat& table, const std::vector<int32_t>& ids);
// d_table + the scatter-sum of d_out's rows into the rows named by ids.
Mat embedding_backward(const Mat& d_table, const Mat& d_out, const std::vector<int32_t>& ids);

}  // namespace coamd::ref
