#pragma once

#include <vector>

#include "ref/ref.h"

namespace coamd::ref {

// Row-wise softmax; a row entirely -inf gives zeros.
Mat softmax_forward(const Mat& in);
// Only the first lengths[r / rows_per_length] entries of row r take part; the rest are zeros.
Mat softmax_masked_forward(const Mat& in, const std::vector<int>& lengths, int rows_per_length);
Mat softmax_backward(const Mat& d_out, const Mat& out);
// Through softmax then dropout: kept = out * mask, d_in = kept * d_kept - out * <d_kept, kept>.
Mat softmax_dropout_backward(const Mat& d_kept, const Mat& out, const Mat& kept);

}  // namespace coamd::ref
