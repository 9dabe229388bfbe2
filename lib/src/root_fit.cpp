// Training's root motion (root_model.h): each trial's root cycle by harmonic regression on
// the phases the joints gave its frames, then the bases by least squares over the cadences.
#include <fmt/format.h>

#include <Eigen/Dense>
#include <cmath>

#include "phasecast/constants.h"
#include "phasecast/error.h"
#include "phasecast/training.h"
#include "portable_math.h"

namespace phasecast {

namespace {

/// [1, cos phi, sin phi, ..., cos K phi, sin K phi] for each phase: rows x (2 K + 1).
Eigen::MatrixXd harmonic_design(const std::vector<double>& phase_rad, int K) {
  Eigen::MatrixXd X(static_cast<Eigen::Index>(phase_rad.size()), 2 * K + 1);
  for (size_t t = 0; t < phase_rad.size(); ++t) {
    const auto r = static_cast<Eigen::Index>(t);
    X(r, 0) = 1.0;
    for (int k = 1; k <= K; ++k) {
      X(r, 2 * k - 1) = portable::cos(k * phase_rad[t]);
      X(r, 2 * k) = portable::sin(k * phase_rad[t]);
    }
  }
  return X;
}

/// Step 1: a trial's root cycle on the C-phase grid, C x 6.
Eigen::MatrixXd root_cycle(const RootTrial& trial, int C, int K, size_t index) {
  const auto T = static_cast<Eigen::Index>(trial.phase_rad.size());
  if (trial.channels.rows() != T || trial.channels.cols() != kRootMotionChannels)
    throw Error(fmt::format("root motion: trial {} has {} x {} channels for {} phases, expected T x {}", index,
                            trial.channels.rows(), trial.channels.cols(), T, kRootMotionChannels));
  if (T < 2 * (2 * K + 1))
    throw Error(fmt::format("root motion: trial {} has {} frames, too few for {} harmonics", index, T, K));
  const Eigen::MatrixXd X = harmonic_design(trial.phase_rad, K);
  const Eigen::MatrixXd coef = X.colPivHouseholderQr().solve(trial.channels);  // (2K + 1) x 6
  std::vector<double> grid(static_cast<size_t>(C));
  for (int c = 0; c < C; ++c) grid[static_cast<size_t>(c)] = kTwoPi * c / C;
  return harmonic_design(grid, K) * coef;
}

}  // namespace

RootModel fit_root_model(const RootFrame& frame, const std::vector<RootTrial>& trials, int phases, int harmonics) {
  constexpr int K = RootModel::kBases;
  if (static_cast<int>(trials.size()) < K)
    throw Error(fmt::format("root motion: {} trials cannot fit {} bases over the cadence", trials.size(), K));
  const Eigen::Index width = static_cast<Eigen::Index>(phases) * kRootMotionChannels;
  Eigen::MatrixXd W(static_cast<Eigen::Index>(trials.size()), K), R(W.rows(), width);
  for (size_t i = 0; i < trials.size(); ++i) {
    const Eigen::MatrixXd cycle = root_cycle(trials[i], phases, harmonics, i);
    const double omega = trials[i].omega_rad_s;
    W.row(static_cast<Eigen::Index>(i)) << 1.0, omega, omega * omega;  // (1)'s weights
    R.row(static_cast<Eigen::Index>(i)) = Eigen::Map<const Eigen::RowVectorXd>(cycle.data(), width);  // column-major
  }
  // Step 2: rho = argmin |R - W rho|^2 over the trials (3 x C*6). Three cadences at least,
  // or the square is not told from the line.
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(W);
  if (qr.rank() < K)
    throw Error(fmt::format("root motion: the trials' cadences take fewer than {} distinct values", K));
  const Eigen::MatrixXd rho = qr.solve(R);
  RootModel model;
  model.frame = frame;
  for (int k = 0; k < K; ++k) {
    const Eigen::RowVectorXd flat = rho.row(k);
    model.bases.push_back(Eigen::Map<const Eigen::MatrixXd>(flat.data(), phases, kRootMotionChannels));
  }
  // Step 3: the frames' residual variance about r(phi, w_i), per channel.
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(kRootMotionChannels), mean(kRootMotionChannels);
  Eigen::Index n = 0;
  for (const RootTrial& trial : trials)
    for (size_t t = 0; t < trial.phase_rad.size(); ++t, ++n) {
      model.mean(trial.phase_rad[t], trial.omega_rad_s, mean);
      sum += (trial.channels.row(static_cast<Eigen::Index>(t)).transpose() - mean).cwiseAbs2();
    }
  model.noise_var = sum / static_cast<double>(std::max<Eigen::Index>(n, 1));
  return model;
}

}  // namespace phasecast
