/// @file
/// What a forecast carries (`[forecast] outputs` and `steps`, docs/protocol.md "3D
/// forecasts"), resolved against the served model once, and one stream's 3D forecast in
/// the wire's single precision.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "config.h"
#include "phasecast/body_forecast.h"
#include "phasecast/estimator/root_tracker.h"
#include "phasecast/model.h"
#include "phasecast/proto/messages.h"

namespace phasecast::daemon {

struct Outputs {
  bool angles = true, root = false, positions = false, positions_std = false;
  int steps = 0;                    ///< published per forecast
  double dt_s = 0.0;                ///< seconds between them

  /// The configured outputs the model can give, `horizon_steps` frames of `model_dt_s`
  /// published as config.steps. Root and positions on a model without a skeleton or root
  /// motion are left out, logged once (naming `source`). Throws Error when forecast.steps
  /// does not divide the horizon's frames.
  static Outputs resolve(const DaemonConfig& config, const Model& model, int horizon_steps, double model_dt_s,
                         const std::string& source);
  bool any_3d() const { return root || positions || positions_std; }
  /// The largest a forecast of these outputs encodes to (a stream id of 64 characters), for
  /// a model of `channels` and `styles`, on skeletons of `joints` at most: what a
  /// subscriber's queue is counted in.
  std::size_t largest_forecast_bytes(int channels, int styles, std::size_t joints) const;
};

/// A stream's root and joint forecasts, and their single-precision copies for the wire.
struct BodyBuffers {
  RootForecast root;
  BodyForecast body;
  Eigen::MatrixXf root_position, root_position_std;  // 3 x N
  Eigen::VectorXf root_heading, root_heading_std;    // N
  NowFrame now;  // the frame's angles (the forecast's first step's where it has none) and root pose
  /// The root forecast into the float copies; `up` the model's up axis (its std there is
  /// the height's, on the floor's axes the position's). Allocates only when N changes.
  void copy_root(int up);
};

/// The forecast view's 3D blocks from `b`, as `outputs` has them.
void add_3d(const Outputs& outputs, const BodyBuffers& b, proto::ForecastView& view);

}  // namespace phasecast::daemon
