#include "ref/reduce.h"

namespace coamd::ref {

Vec column_sums(const Mat& in) { return in.colwise().sum().transpose(); }

double l2_norm(const Vec& x) { return x.norm(); }

}  // namespace coamd::ref
