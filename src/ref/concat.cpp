#include "ref/concat.h"

namespace coamd::ref {

Mat concat_forward(const std::vector<Mat>& parts) {
  int64_t rows = parts.empty() ? 0 : parts[0].rows(), cols = 0;
  for (const Mat& p : parts) cols += p.cols();
  Mat out(rows, cols);
  int64_t col = 0;
  for (const Mat& p : parts) {
    out.middleCols(col, p.cols()) = p;
    col += p.cols();
  }
  return out;
}

std::vector<Mat> concat_backward(const Mat& d_out, const std::vector<int64_t>& widths) {
  std::vector<Mat> parts;
  int64_t col = 0;
  for (int64_t w : widths) {
    parts.push_back(d_out.middleCols(col, w));
    col += w;
  }
  return parts;
}

}  // namespace coamd::ref
