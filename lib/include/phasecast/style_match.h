/// @file
/// Which training style a stream moves in: the nearest training trial by posture.
///
/// What the estimator knows of a person after a few seconds is its style w (J) and its
/// offsets o (D, degrees), that is the person's mean cycle y(phi) = sum_j w_j mu_j(phi) + o
/// (eq. 12). Styles differ most in how the body is held (a stoop, a swagger, arms kept
/// close), which is that cycle averaged over the phase, the posture
///
///   (1) p = B w + o,   B (D x J): each basis mu_j averaged over the training phase grid.
///
/// Each training trial keeps its own posture p_i, from its aligned mean cycle, at full
/// rank (Model::TrainingStyle::posture_deg). The distance to trial i is the RMS of the
/// per-channel z-scores, each channel scaled by how much the training trials' postures
/// differ in it, and by how well a posture is known from one cycle of noisy frames:
///
///   (2) sigma_c^2 = var_i(p_ic) + R_c / n,   n = frames in the mean training cycle,
///   (3) d_i = sqrt( (1/D') sum_{c: sigma_c > 0} ((p_c - p_ic) / sigma_c)^2 ),
///
/// D' the channels with sigma_c > 0. Without the noise term a channel in which the trials
/// differ only by noise would weigh as much as one that tells them apart. The style vector alone keeps too little of a trial's posture to
/// tell 15 one-take styles apart: docs/algorithm.md section 10 has the measurements.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "phasecast/model.h"

namespace phasecast {

/// Distances from one posture to every training trial (eq. 3), in Model::training order.
struct StyleMatch {
  int nearest = -1;              ///< index into Model::training
  std::vector<double> distance;  ///< per training trial, RMS z-score
};

/// The training trials' indices, nearest first (ties in training order).
std::vector<size_t> nearest_first(const StyleMatch& match);

class StyleMatcher {
 public:
  /// Why `model` cannot be matched against, or "" when it can: fewer than two training
  /// trials, trials without a posture (a model written before they kept one), or
  /// postures that are all the same.
  static std::string unavailable_because(const Model& model);

  /// Throws Error with unavailable_because(model) when that is not empty.
  explicit StyleMatcher(const Model& model);

  /// The posture (eq. 1) of style `style` (J) with offsets `offset_deg` (D), into
  /// `posture_deg` (D; resized only when its size differs).
  void posture(const Eigen::VectorXd& style, const Eigen::VectorXd& offset_deg, Eigen::VectorXd& posture_deg) const;

  /// The nearest training trial to the posture of `style` and `offset_deg`.
  StyleMatch match(const Eigen::VectorXd& style, const Eigen::VectorXd& offset_deg) const;
  /// The nearest training trial to `posture_deg` (D, degrees).
  StyleMatch match_posture(const Eigen::VectorXd& posture_deg) const;

  int trial_count() const { return static_cast<int>(postures_deg_.cols()); }
  const std::string& trial(int i) const { return trials_.at(static_cast<size_t>(i)); }

 private:
  Eigen::MatrixXd basis_posture_deg_;  ///< B, D x J (eq. 1)
  Eigen::MatrixXd postures_deg_;       ///< p_i as columns, D x S
  Eigen::VectorXd inverse_sigma_;      ///< 1 / sigma_c (eq. 2), 0 where sigma_c = 0
  int informative_ = 0;                ///< D'
  std::vector<std::string> trials_;
};

}  // namespace phasecast
