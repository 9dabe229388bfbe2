#include "phasecast/style_match.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "phasecast/constants.h"
#include "phasecast/error.h"

namespace phasecast {

namespace {

/// B (eq. 1): basis j's mean over the C training phases, as column j.
Eigen::MatrixXd basis_postures(const Model& model) {
  const int D = model.channel_count(), J = model.style_count();
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(D, J);
  for (int j = 0; j < J; ++j) {
    const Eigen::VectorXd unit = Eigen::VectorXd::Unit(J, j);
    for (int c = 0; c < model.phases; ++c) B.col(j) += model.mean(kTwoPi * c / model.phases, unit);
  }
  return B / model.phases;
}

/// (2) sigma_c: the spread of the trials' postures (D x S) per channel, and the noise of a
/// posture averaged over one mean training cycle of frames with the model's noise R.
Eigen::VectorXd posture_spread(const Model& model, const Eigen::MatrixXd& postures) {
  const Eigen::VectorXd mean = postures.rowwise().mean();
  const Eigen::VectorXd between2 =
      (postures.colwise() - mean).array().square().rowwise().sum() / static_cast<double>(postures.cols());
  double cycle_frames = 0.0;
  for (const TrainingStyle& t : model.training) cycle_frames += t.period_s * model.rate_hz / model.training.size();
  return (between2 + model.r_deg2 / std::max(cycle_frames, 1.0)).cwiseSqrt();
}

/// Below this spread (degrees) a channel is taken as the same in every trial.
constexpr double kSameDeg = 1e-9;

}  // namespace

std::string StyleMatcher::unavailable_because(const Model& model) {
  if (model.training.size() < 2)
    return fmt::format("the model has {} training trial(s), and matching needs at least 2", model.training.size());
  for (const TrainingStyle& t : model.training)
    if (t.posture_deg.size() != model.channel_count())
      return "training trial " + t.trial + " has no posture (the model was written before trials kept one; retrain it)";
  Eigen::MatrixXd postures(model.channel_count(), static_cast<Eigen::Index>(model.training.size()));
  for (size_t i = 0; i < model.training.size(); ++i) postures.col(static_cast<Eigen::Index>(i)) = model.training[i].posture_deg;
  if (posture_spread(model, postures).maxCoeff() <= kSameDeg) return "the training trials all have the same posture";
  return "";
}

StyleMatcher::StyleMatcher(const Model& model) : basis_posture_deg_(basis_postures(model)) {
  if (const std::string why = unavailable_because(model); !why.empty()) throw Error("style match: " + why);
  const auto S = static_cast<Eigen::Index>(model.training.size());
  postures_deg_.resize(model.channel_count(), S);
  for (Eigen::Index i = 0; i < S; ++i) {
    postures_deg_.col(i) = model.training[static_cast<size_t>(i)].posture_deg;
    trials_.push_back(model.training[static_cast<size_t>(i)].trial);
  }
  const Eigen::VectorXd sigma = posture_spread(model, postures_deg_);
  inverse_sigma_ = Eigen::VectorXd::Zero(sigma.size());
  for (Eigen::Index c = 0; c < sigma.size(); ++c) {
    if (sigma(c) <= kSameDeg) continue;  // tells no trial from another
    inverse_sigma_(c) = 1.0 / sigma(c);
    ++informative_;
  }
}

void StyleMatcher::posture(const Eigen::VectorXd& style, const Eigen::VectorXd& offset_deg,
                           Eigen::VectorXd& posture_deg) const {
  if (style.size() != basis_posture_deg_.cols() || offset_deg.size() != basis_posture_deg_.rows())
    throw Error(fmt::format("StyleMatcher::posture: style has {} entries and offsets {}, expected J = {} and D = {}",
                            style.size(), offset_deg.size(), basis_posture_deg_.cols(), basis_posture_deg_.rows()));
  posture_deg.noalias() = basis_posture_deg_ * style;  // (1)
  posture_deg += offset_deg;
}

StyleMatch StyleMatcher::match(const Eigen::VectorXd& style, const Eigen::VectorXd& offset_deg) const {
  Eigen::VectorXd p;
  posture(style, offset_deg, p);
  return match_posture(p);
}

StyleMatch StyleMatcher::match_posture(const Eigen::VectorXd& posture_deg) const {
  if (posture_deg.size() != postures_deg_.rows())
    throw Error(fmt::format("StyleMatcher::match_posture: posture has {} entries, expected D = {}", posture_deg.size(),
                            postures_deg_.rows()));
  if (!posture_deg.allFinite()) throw Error("StyleMatcher::match_posture: posture is not finite");
  StyleMatch m;
  m.distance.resize(static_cast<size_t>(postures_deg_.cols()));
  for (Eigen::Index i = 0; i < postures_deg_.cols(); ++i) {
    const double z2 = ((posture_deg - postures_deg_.col(i)).cwiseProduct(inverse_sigma_)).squaredNorm();  // (3)
    m.distance[static_cast<size_t>(i)] = std::sqrt(z2 / informative_);
    if (m.nearest < 0 || m.distance[static_cast<size_t>(i)] < m.distance[static_cast<size_t>(m.nearest)])
      m.nearest = static_cast<int>(i);
  }
  return m;
}

std::vector<size_t> nearest_first(const StyleMatch& match) {
  std::vector<size_t> order(match.distance.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return match.distance[a] < match.distance[b]; });
  return order;
}

}  // namespace phasecast
