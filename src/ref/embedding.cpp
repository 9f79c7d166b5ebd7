#include "ref/embedding.h"

namespace coamd::ref {

Mat embedding_forward(const Mat& table, const std::vector<int32_t>& ids) {
  Mat out(static_cast<int64_t>(ids.size()), table.cols());
  for (size_t k = 0; k < ids.size(); ++k) out.row(k) = table.row(ids[k]);
  return out;
}

Mat embedding_backward(const Mat& d_table, const Mat& d_out, const std::vector<int32_t>& ids) {
  Mat grad = d_table;
  for (size_t k = 0; k < ids.size(); ++k) grad.row(ids[k]) += d_out.row(k);
  return grad;
}

}  // namespace coamd::ref
