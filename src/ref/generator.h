// Double references of the generator's training objective (models/generator.h): the training
// mask, the flow-matching loss over transformer + head with its gradients, and one ODE step.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "models/generator.h"
#include "ref/params.h"

namespace coamd::ref {

// The twin of models::training_mask, written as the spec states it (one pass per sample: the
// ratio, the n smallest order scores, the corruption draw).
models::TrainingMask training_mask(const models::GeneratorConfig& config,
                                   const std::vector<int>& lengths, int length, uint64_t seed);

// x_t = t x1 + (1 - t) x0 and u = x1 - x0, one t per row.
struct FlowPath {
  Mat x_t, u;
};
FlowPath flow_path(const Mat& x1, const Mat& x0, const Vec& t);

// The loss of models::Generator::forward for the batch and step seed, in double, with the
// parameters under "transformer." and "head."; with grads, also every parameter's gradient.
double generator_loss(const models::GeneratorConfig& config, const ParamMap& params,
                      const models::GeneratorBatch& batch, uint64_t step_seed,
                      ParamMap* grads = nullptr);

// CFG: v_u + s (v_c - v_u).
Mat guided_velocity(const Mat& v_cond, const Mat& v_uncond, double scale);
// One step of dx/dt = v(x, t) from t to t + dt.
using VelocityField = std::function<Mat(const Mat& x, double t)>;
Mat ode_step(const VelocityField& v, const Mat& x, double t, double dt, models::OdeSolver solver);

}  // namespace coamd::ref
