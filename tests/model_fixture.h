/// @file
/// A small trained model from synthetic trials, shared by estimator-level tests.
#pragma once

#include <memory>

#include "phasecast/training.h"
#include "synthetic.h"

namespace phasecast::test {

/// Styles of the synthetic training trials (J = 2 mixtures of the synthetic bases).
inline std::vector<Eigen::Vector2d> training_styles() {
  return {{1.0, 0.2}, {0.9, 0.5}, {1.1, -0.2}, {0.8, 0.1}, {1.0, 0.8}, {1.2, 0.3}};
}

/// Train once per process: 6 trials, D = 12, J = 2, C = 32, periods 0.7-1.2 s.
inline std::shared_ptr<const Model> synthetic_model() {
  static const std::shared_ptr<const Model> model = [] {
    const double periods[] = {1.05, 0.95, 1.2, 0.75, 0.7, 0.88};
    std::vector<MotionClip> clips;
    const auto styles = training_styles();
    for (size_t s = 0; s < styles.size(); ++s)
      clips.push_back(make_clip(std::string(1, 't').append(std::to_string(s)), styles[s], periods[s], 0.5 * s, 3.0, 12,
                                120.0, 0.3, static_cast<unsigned>(s + 1)));
    TrainOptions o;
    o.styles = 2;
    o.phases = 32;
    o.map_iterations = 50;
    return std::make_shared<const Model>(train_model(clips, o));
  }();
  return model;
}

/// A model with only root motion, made by hand (root_model.h): over C = 8 phases,
/// 1.0 + omega / 12 m/s forward (1.5 at omega = 6 rad/s), 0.9 m high, no turn; noise
/// 0.1 m/s on each floor axis and 10 deg/s of yaw rate. The body root faces its +Z, up is Y.
inline std::shared_ptr<const Model> root_walker_model() {
  auto m = std::make_shared<Model>();
  RootModel r;
  Eigen::MatrixXd shared = Eigen::MatrixXd::Zero(8, kRootMotionChannels), per_omega = shared, per_omega2 = shared;
  shared.col(0).setConstant(1.0);
  shared.col(3).setConstant(0.9);
  per_omega.col(0).setConstant(1.0 / 12.0);
  r.bases = {shared, per_omega, per_omega2};
  r.noise_var = (Eigen::VectorXd(kRootMotionChannels) << 0.01, 0.01, 100.0, 1e-4, 1.0, 1.0).finished();
  m->root_motion = r;
  return m;
}

}  // namespace phasecast::test
