#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "model_fixture.h"
#include "synthetic.h"
#include "phasecast/constants.h"
#include "phasecast/estimator/acquisition.h"

namespace phasecast::acquisition_test {  // its own, so that a unity build of the tests sees no clash
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kRateHz = 60.0;

/// The synthetic model's poses along a track, kept in a history as the estimator keeps them.
struct Fixture {
  std::shared_ptr<const Model> model = test::synthetic_model();
  std::shared_ptr<const BasisTable> table = std::make_shared<const BasisTable>(*model);
  int D = model->channel_count();
  Eigen::VectorXd style = model->mean_style, offset = Eigen::VectorXd::Zero(D);
  Eigen::VectorXd r = Eigen::VectorXd::Constant(D, 1.0);
  FrameHistory history{D, 72};
  SearchModel pose{style, offset, r};

  Eigen::VectorXd frame(double phase) const {
    Eigen::VectorXd mu(D), dmu(D);
    table->mean(phase, style, mu, dmu);
    return mu;
  }
  /// `frames` frames at kRateHz of a track at omega that is at phase_end at t_end_s; the
  /// filter's phase after each is the true one plus filter_off_rad. Returns the latest frame.
  Eigen::VectorXd walk(double phase_end, double omega, double t_end_s, int frames, double filter_off_rad = 0.0) {
    for (int i = frames - 1; i >= 0; --i) {
      const double phase = phase_end - omega * i / kRateHz;
      history.push(t_end_s - i / kRateHz, frame(phase));
      history.set_latest_phase(std::fmod(phase + filter_off_rad + 8 * kTwoPi, kTwoPi));
    }
    return history.frame(1);
  }
};

/// The estimator's use: the lost-lock check, then the re-acquisition when it is due.
std::optional<Lock> check(Acquisition& acq, const Fixture& f, double t_s, const Eigen::VectorXd& y,
                          const TrackNow& track) {
  if (!acq.lock_lost(t_s, track.omega_rad_s, f.history.size())) return std::nullopt;
  return acq.relock(f.history, f.pose, t_s, y, track);
}

/// The wrapped difference of two phases, rad, in [0, pi].
using test::phase_error;

TEST(Acquisition, TheInitialSpeedIsTheTrainingsMeanAndItsSpreadTheirs) {
  Fixture f;
  Acquisition acq(f.model, f.table, {});
  double mean = 0.0;
  for (const auto& t : f.model->training) mean += kTwoPi / t.period_s;
  mean /= static_cast<double>(f.model->training.size());
  EXPECT_NEAR(acq.omega_mean(), mean, 1e-12);
  EXPECT_GE(acq.omega_spread(), 0.1);
  EXPECT_LT(acq.omega_spread(), f.model->omega_max - f.model->omega_min);
}

TEST(Acquisition, OneFrameFindsItsPhaseWithinTheGrid) {
  Fixture f;
  Acquisition acq(f.model, f.table, {});
  for (double phase : {0.4, 2.0, 4.1, 5.9}) {
    const Eigen::VectorXd y = f.frame(phase);
    const Lock lock = acq.search(f.history, f.pose, 0.0, y, 1);
    EXPECT_LE(phase_error(lock.phase_rad, phase), kTwoPi / Acquisition::kInitPhases) << phase;
    EXPECT_EQ(lock.omega_rad_s, acq.omega_mean());  // one frame cannot tell the speed
  }
}

TEST(Acquisition, RecentFramesTellThePhaseAndTheSpeed) {
  Fixture f;
  Acquisition acq(f.model, f.table, {});
  const double omega = f.model->omega_min + (f.model->omega_max - f.model->omega_min) * 5.0 / 6.0;  // a grid speed
  const Eigen::VectorXd y = f.walk(3.0, omega, 2.0, 12);
  const Lock lock = acq.search(f.history, f.pose, 2.0, y, 12);
  EXPECT_LE(phase_error(lock.phase_rad, 3.0), kTwoPi / Acquisition::kInitPhases);
  EXPECT_NEAR(lock.omega_rad_s, omega, 1e-9);
}

TEST(Acquisition, APlausibleSpeedIsNeverReacquired) {
  Fixture f;
  Acquisition acq(f.model, f.table, {});
  const double omega = 0.5 * (f.model->omega_min + f.model->omega_max);
  for (int i = 0; i < 10; ++i) {
    const double t = 1.0 + i / kRateHz;
    const Eigen::VectorXd y = f.walk(omega * t, omega, t, 1);
    EXPECT_FALSE(check(acq, f, t, y, {0.3, omega, 0.0, -kInf}));  // even a wrong phase
  }
}

TEST(Acquisition, AnImplausibleSpeedThatExplainsNothingIsReacquiredAfterItsFrames) {
  Fixture f;
  Acquisition acq(f.model, f.table, {});
  const double omega = 0.5 * (f.model->omega_min + f.model->omega_max);
  f.walk(omega * 1.0, omega, 1.0, 40, 1.0);  // the filter has been 1 rad out
  const double wild = 2.0 * f.model->omega_max;  // the filter ran away
  std::optional<Lock> lock;
  int frames = 0;
  for (double t = 1.0 + 1.0 / kRateHz; !lock && frames < 10; t += 1.0 / kRateHz, ++frames) {
    const Eigen::VectorXd y = f.walk(omega * t, omega, t, 1, 1.0);
    lock = check(acq, f, t, y, {omega * t + 1.0, wild, 0.0, -kInf});
    if (lock) {
      EXPECT_LE(phase_error(lock->phase_rad, omega * t), 0.1);
      EXPECT_NEAR(lock->omega_rad_s, omega, (f.model->omega_max - f.model->omega_min) / 6.0);
    }
  }
  EXPECT_TRUE(lock.has_value());
  EXPECT_EQ(frames, Acquisition::kImplausibleFrames);
}

TEST(Acquisition, AnOddSpeedThatTheTracksPastVouchesForIsKept) {
  Fixture f;
  Acquisition acq(f.model, f.table, {});
  const double slow = 0.6 * f.model->omega_min;  // slower than anyone in training, and real
  f.walk(slow * 2.0, slow, 2.0, 60);
  for (int i = 1; i <= 2 * Acquisition::kImplausibleFrames; ++i) {
    const double t = 2.0 + i / kRateHz;
    const Eigen::VectorXd y = f.walk(slow * t, slow, t, 1);
    EXPECT_FALSE(check(acq, f, t, y, {std::fmod(slow * t, kTwoPi), slow, 0.0, -kInf})) << i;
  }
  // The same past, but the pose was held still until just now: it cannot vouch.
  Acquisition unvouched(f.model, f.table, {});
  std::optional<Lock> lock;
  for (int i = 1; i <= Acquisition::kImplausibleFrames; ++i) {
    const double t = 2.2 + i / kRateHz;
    const Eigen::VectorXd y = f.walk(slow * t, slow, t, 1);
    lock = check(unvouched, f, t, y, {std::fmod(slow * t, kTwoPi), slow, 0.0, t - 0.1});
  }
  EXPECT_TRUE(lock.has_value());
}

}  // namespace
}  // namespace phasecast::acquisition_test
