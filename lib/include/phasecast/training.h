/// @file
/// The offline training pipeline (paper section 2, docs/algorithm.md, section 2):
/// CMU trials -> deglitched 60 Hz joint angles -> period and phase alignment ->
/// mean cycles -> SVD bilinear factorisation -> MAP refinement -> one GP per basis
/// -> noise estimates -> Model.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "phasecast/alignment.h"
#include "phasecast/factorisation.h"
#include "phasecast/mocap.h"
#include "phasecast/model.h"
#include "phasecast/reference_angles.h"
#include "phasecast/root_model.h"

namespace phasecast {

struct TrainOptions {
  int styles = 4;              ///< J, style components
  int phases = 64;             ///< C, phases per cycle
  double rate_hz = 60.0;       ///< frames are resampled to this rate
  double max_jump_deg = 90.0;  ///< frame-to-frame jumps above this are removed (deglitch)
  int alignment_phases = 512;  ///< fine phase grid used for alignment
  int alignment_iterations = 10; ///< rank-J re-alignment rounds after cross-correlation (0: paper)
  bool map_refinement = true;  ///< run the MAP step (eq. 7-10) after the SVD
  /// Learn the joint angles from each joint's mean orientation over the trials rather than
  /// from the file's zero pose (reference_angles.h; for BVH, whose zero pose is arbitrary).
  /// The model's skeleton records the references; its channels are then such angles.
  bool reference_angles = false;
  int map_iterations = 300;
  PeriodOptions period;
};

struct TrialReport {
  std::string name;
  int frames = 0;           ///< at the training rate
  bool used = false;
  std::string excluded_because;  ///< empty when used
  double period_s = 0.0;
  double period_score = 0.0;     ///< normalised autocorrelation at the period
  int cycles = 0;                ///< whole cycles averaged into the mean cycle
  double phase_shift_rad = 0.0;
  double rmse_deg = 0.0;         ///< mean-cycle reconstruction RMSE, degrees
  int wraps_removed = 0;
  int jumps_removed = 0;
};

struct TrainReport {
  std::vector<TrialReport> trials;
  std::string reference_trial;     ///< the shortest-period trial, phase 0 of the model
  Eigen::VectorXd singular_values;
  bool map_ran = false;
  MapReport map;
  std::vector<GpHyper> gp_hyper;
  std::vector<double> gp_log_likelihood;
};

using Progress = std::function<void(const std::string&)>;

/// The clips with their joint angles from the mean orientation of each joint over them
/// all (reference_angles.h), on the first clip's skeleton with those references. Throws
/// Error when a clip has no skeleton or one of other channels.
std::vector<MotionClip> with_reference_angles(const std::vector<MotionClip>& clips);

/// One trial for fitting: its root motion channels per frame (T x 6, root_motion()
/// without the heading), the phase the joints gave each frame (T, rad), and its cadence
/// (rad/s).
struct RootTrial {
  Eigen::MatrixXd channels;
  std::vector<double> phase_rad;
  double omega_rad_s = 0.0;
};

/// The root model over `trials` on a grid of `phases` (root_model.h, eq. 1): each trial's
/// cycle by a harmonic regression of `harmonics` orders, then rho by least squares over
/// the cadences. Throws Error when the trials are fewer than the bases, their cadences
/// take fewer than three values, or a trial has fewer frames than the regression has terms.
RootModel fit_root_model(const RootFrame& frame, const std::vector<RootTrial>& trials, int phases, int harmonics = 4);

/// Train a model from clips recorded on compatible skeletons (joint channels
/// matched by name to the first clip's layout). Non-periodic trials are excluded
/// and reported. Throws Error when fewer trials remain than style components.
/// Deterministic: the same clips and options give the same model.
Model train_model(const std::vector<MotionClip>& clips, const TrainOptions& options,
                  TrainReport* report = nullptr, const Progress& progress = {});

}  // namespace phasecast
