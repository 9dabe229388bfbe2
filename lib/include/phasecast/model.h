/// @file
/// A trained phasecast model and its versioned, self-describing file format.
///
/// File layout (msgpack): a map {"magic": "phasecast-model", "format": 1,
/// "crc32": CRC-32 of payload, "payload": bin}, where the payload is itself a
/// msgpack map holding everything below. Matrices are {"rows", "cols", "data"} with
/// data column-major float64. Each basis is stored as its hyperparameters and its
/// weights K^-1 Y (C x D); K^-1 itself follows from them and is rebuilt on load.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "phasecast/gp.h"
#include "phasecast/root_model.h"
#include "phasecast/skeleton.h"

namespace phasecast {

/// One training trial as the model remembers it.
struct TrainingStyle {
  std::string trial;        ///< e.g. "08_02"
  double period_s = 0.0;    ///< full cycle, seconds
  double phase_shift = 0.0; ///< alignment shift, radians in [0, 2 pi)
  double rmse_deg = 0.0;    ///< mean-cycle reconstruction RMSE over D channels, degrees
  Eigen::VectorXd style;    ///< w_s, J
  /// D, degrees: the trial's aligned mean cycle averaged over the phase, its posture.
  /// What tells one style from another (style_match.h). Optional in the file: empty in a
  /// model written before it existed.
  Eigen::VectorXd posture_deg;
};

struct Model {
  static constexpr int kFormatVersion = 1;
  // Bounds on what a file may declare: every buffer of the estimator is sized from them,
  // and a basis's K^-1 is C x C, so a file cannot make a loader allocate without bound.
  static constexpr int kMaxChannels = 4096;  ///< D
  static constexpr int kMaxStyles = 32;      ///< J
  static constexpr int kMaxPhases = 1024;    ///< C
  static constexpr double kMaxRateHz = 10000.0;
  static constexpr double kMaxOmegaRadS = 100.0;  ///< 16 cycles a second: no human motion is faster
  static constexpr std::size_t kMaxFileBytes = std::size_t{256} << 20;  ///< the shipped model is 182 KB

  std::vector<std::string> channels;  ///< D channel names, `bone.dof`
  double rate_hz = 60.0;              ///< frame rate the model was trained at
  int phases = 64;                    ///< C, training phase grid
  std::vector<PhaseGp> bases;         ///< mu_j, J of them (eq. 11), each over D channels
  std::vector<TrainingStyle> training;  ///< S trials
  Eigen::VectorXd mean_style;         ///< J, mean of the training styles
  Eigen::VectorXd singular_values;    ///< spectrum of the factorisation (eq. 6)
  /// Transition noise as spectral densities: Q(dt) = dt * diag(q_omega, q_phase)
  /// for x = [omega, phi]. Units rad^2/s^3 and rad^2/s.
  double q_omega = 0.0;
  double q_phase = 0.0;
  Eigen::VectorXd r_deg2;             ///< D, observation noise variance, degrees^2
  double omega_min = 0.0;             ///< slowest training cycle, rad/s
  double omega_max = 0.0;             ///< fastest training cycle, rad/s
  std::string producer;               ///< program and version that trained it
  /// The skeleton of the first training trial (every channel above is one of its
  /// channels), or null for a model trained on clips without one. Optional in the file:
  /// a model written before it existed loads without it, and older readers skip it.
  std::shared_ptr<const Skeleton> skeleton;
  /// How the skeleton's body root moves over the cycle, by cadence (root_model.h), or empty
  /// for a model trained without root motion. Optional in the file, as the skeleton is;
  /// it needs the skeleton.
  std::optional<RootModel> root_motion;
  std::uint32_t crc32 = 0;            ///< payload checksum as read from / written to the file

  int style_count() const { return static_cast<int>(bases.size()); }
  int channel_count() const { return static_cast<int>(channels.size()); }

  /// Style-specific mean sum_j w_j mu_j(g(phi)) (eq. 12), D channels, degrees.
  Eigen::VectorXd mean(double phi, const Eigen::VectorXd& style) const;
  /// Style-specific variance sum_j w_j^2 s_j(g(phi)) + R (eq. 12), D channels, degrees^2.
  Eigen::VectorXd variance(double phi, const Eigen::VectorXd& style) const;

  /// Throws Error naming the first field that is wrong: dimensions that disagree or exceed
  /// the bounds above, a value that is not finite, or one out of its range (a rate,
  /// speed, noise or GP hyperparameter that is not positive, duplicate channel names, a
  /// skeleton that is inconsistent or lacks a channel).
  void validate() const;
};

/// Serialise to the file format (deterministic: the same model gives the same bytes).
std::vector<std::uint8_t> encode_model(const Model& model);
/// Parse the file format; `source` names the file in errors. Rejects wrong magic,
/// unsupported format versions, checksum mismatch, truncation and missing fields.
Model decode_model(const std::vector<std::uint8_t>& bytes, const std::string& source);

void save_model(const Model& model, const std::filesystem::path& path);

/// Read and decode a model file. Only a regular file of at most kMaxFileBytes is read
/// (a FIFO, device or directory is refused before any read, and opening never blocks);
/// with follow_symlink false, a path whose last component is a symbolic link is refused.
/// Throws Error naming the file and the problem.
Model load_model(const std::filesystem::path& path, bool follow_symlink = true);

}  // namespace phasecast
