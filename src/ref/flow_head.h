// Double reference of models::flow_head (same formula, config and parameter names), composed of
// the other ref:: functions.
#pragma once

#include <string>
#include <vector>

#include "models/flow_head.h"
#include "ref/params.h"

namespace coamd::ref {

struct FlowHeadBlockForward {
  Mat ada, ln, h, f1, a1, f2, out;
  Vec mean, rstd;
};
struct FlowHeadForward {
  Mat t_freq, t1, t1s, y, sy, x0, final_ada, ln_f, hf, v;
  Vec mean_f, rstd_f;
  std::vector<FlowHeadBlockForward> blocks;
};
// x_t [N, D], t [N], z [N, W]; parameters under "<prefix>...".
FlowHeadForward flow_head_forward(const models::FlowHeadConfig& config, const ParamMap& params,
                                  const std::string& prefix, const Mat& x_t, const Vec& t,
                                  const Mat& z);
struct FlowHeadBackward {
  Mat d_z;
  ParamMap grads;
};
FlowHeadBackward flow_head_backward(const models::FlowHeadConfig& config, const ParamMap& params,
                                    const std::string& prefix, const Mat& d_v,
                                    const FlowHeadForward& fwd, const Mat& x_t, const Mat& z);

}  // namespace coamd::ref
