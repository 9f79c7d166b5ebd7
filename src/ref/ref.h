// CPU references in double precision (Eigen). Every op in src/ops has its twin here under the same
// name; tests check the OpenCL result against it, and its backward against finite differences.
#pragma once

#include <Eigen/Dense>

namespace coamd::ref {

using Vec = Eigen::VectorXd;
using Mat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

}  // namespace coamd::ref
