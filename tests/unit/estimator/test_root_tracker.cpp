// The root tracker: a person's own speed, turn and height followed from their poses, and
// the root's path forecast from the last one, on a root model made by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <numbers>

#include "phasecast/error.h"
#include "model_fixture.h"
#include "phasecast/estimator/root_tracker.h"

namespace phasecast::root_tracker_test {  // its own, so that a unity build of the tests sees no clash
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kRateHz = 60.0;

/// The pose of a body root at `position` facing heading_rad about +Y (from +Z towards +X).
RootPose facing(const Eigen::Vector3d& position, double heading_rad) {
  RootPose p;
  p.position_m = position;
  p.orientation << std::cos(heading_rad), 0, std::sin(heading_rad), 0, 1, 0, -std::sin(heading_rad), 0, std::cos(heading_rad);
  return p;
}

constexpr double kOmega = 6.0;  // the cadence, rad/s: the model's 1.5 m/s

TEST(RootTracker, WithoutAPoseTheRootGoesAheadFromTheOriginAtTheModelsSpeed) {
  const RootTracker tracker(test::root_walker_model(), RootTrackerConfig{});
  RootForecast f;
  tracker.forecast(0.0, kOmega, 30, 1.0 / kRateHz, f);
  ASSERT_EQ(f.position_m.cols(), 30);
  for (int k = 1; k <= 30; ++k) {
    const double t = k / kRateHz;
    EXPECT_LT((f.position_m.col(k - 1) - Eigen::Vector3d(0, 0.9, 1.5 * t)).norm(), 1e-12) << k;
    EXPECT_NEAR(f.heading_rad(k - 1), 0.0, 1e-12);
    EXPECT_NEAR(f.position_sd_m(k - 1), 0.1 * t, 1e-12) << "per floor axis; a speed error persists: it grows with k";
    EXPECT_NEAR(f.heading_sd_rad(k - 1), 10.0 * kPi / 180.0 * t, 1e-12);
  }
}

/// Poses of a person walking at speed_m_s, turning at turn_deg_s, at height_m, from t0_s to
/// t1_s, fed to the tracker; returns the last.
RootPose walk(RootTracker& tracker, RootPose from, double speed_m_s, double turn_deg_s, double height_m, double t0_s,
              double t1_s) {
  double psi = root_heading_rad(RootFrame{}, from.orientation);
  for (double t = t0_s; t < t1_s - 1e-9; t += 1.0 / kRateHz) {
    psi += turn_deg_s * kPi / 180.0 / kRateHz;
    Eigen::Vector3d x = from.position_m + speed_m_s / kRateHz * Eigen::Vector3d(std::sin(psi), 0, std::cos(psi));
    x.y() = height_m;
    from = facing(x, psi);
    tracker.observe(t, from, 0.0, kOmega);
  }
  return from;
}

TEST(RootTracker, APersonsOwnSpeedHeightAndTurnAreFollowedAndForecast) {
  RootTracker tracker(test::root_walker_model(), RootTrackerConfig{});
  // 8 s along +X (heading 90 deg) at 1.2 m/s, 0.95 m high: four of the person's time constants.
  RootPose last = walk(tracker, facing({0, 0.95, 0}, kPi / 2), 1.2, 0.0, 0.95, 0.0, 8.0);
  EXPECT_NEAR(tracker.offsets()(0), 1.2 - 1.5, 0.02);
  EXPECT_NEAR(tracker.offsets()(3), 0.05, 0.002);
  RootForecast f;
  tracker.forecast(0.0, kOmega, 30, 1.0 / kRateHz, f);
  const Eigen::Vector3d expected = last.position_m + Eigen::Vector3d(1.2 * 0.5, 0, 0);
  EXPECT_LT((f.position_m.col(29) - expected).norm(), 0.02) << f.position_m.col(29).transpose();
  EXPECT_NEAR(f.heading_rad(29), kPi / 2, 1e-3);
  EXPECT_LT(f.position_sd_m(29), std::sqrt(0.02) * 0.5) << "a steady walk is known better than the model's noise";
  // A sudden turn at 40 deg/s: 1.5 s later (five of the turn's time constants) the
  // forecast turns with it. Then a slowing to 0.8 m/s, followed over 8 s.
  last = walk(tracker, last, 1.2, 40.0, 0.95, 8.0, 9.5);
  tracker.forecast(0.0, kOmega, 30, 1.0 / kRateHz, f);
  EXPECT_NEAR(std::remainder(f.heading_rad(29) - root_heading_rad(RootFrame{}, last.orientation), 2 * kPi),
              40.0 * kPi / 180.0 * 0.5, 0.02);
  last = walk(tracker, last, 0.8, 40.0, 0.95, 9.5, 17.5);
  tracker.forecast(0.0, kOmega, 30, 1.0 / kRateHz, f);
  const double psi0 = root_heading_rad(RootFrame{}, last.orientation);
  EXPECT_NEAR(std::remainder(f.heading_rad(29) - psi0, 2 * kPi), 40.0 * kPi / 180.0 * 0.5, 0.02);
  const double travelled = (f.position_m.col(29) - last.position_m).norm();
  EXPECT_NEAR(travelled, 0.8 * 0.5, 0.03) << "slowed with the person (a chord of the turn)";
}

TEST(RootTracker, APersonTurningOnTheSpotTurnsByTheHeadingAndOneWalkingByTheChords) {
  // Turning at 40 deg/s for 3 s: on the spot (no chord to take a direction from), the
  // heading's change over a cycle is the turn; walking a circle at 1.2 m/s, the chords'.
  for (const double speed_m_s : {0.0, 1.2}) {
    RootTracker tracker(test::root_walker_model(), RootTrackerConfig{});
    const RootPose last = walk(tracker, facing({0, 0.95, 0}, 0.0), speed_m_s, 40.0, 0.95, 0.0, 3.0);
    RootForecast f;
    tracker.forecast(0.0, kOmega, 30, 1.0 / kRateHz, f);
    const double turned_rad = std::remainder(f.heading_rad(29) - root_heading_rad(RootFrame{}, last.orientation), 2 * kPi);
    EXPECT_NEAR(turned_rad, 40.0 * kPi / 180.0 * 0.5, 0.01) << speed_m_s << " m/s";
  }
}

TEST(RootTracker, AnAcceleratingWalkerIsFollowedWithTheLagOfAStepNotOfACycle) {
  // Along +Z from 1.0 m/s at a = 0.2 m/s^2, the speed swinging 0.15 m/s twice a cycle (a
  // step each); after 3 s the forecast at 0.5 s carries on at the mean speed over the last
  // step, P/4 old: it falls short by a (P/4 H + H^2 / 2), 5 cm, where the mean over the
  // last cycle (P/2 old) would fall 8 cm short. The swing averages out over a step.
  RootTracker tracker(test::root_walker_model(), RootTrackerConfig{});
  const double dt = 1.0 / kRateHz, a = 0.2, period = 2 * kPi / kOmega, H = 0.5;
  auto speed = [&](double t) { return 1.0 + a * t + 0.15 * std::sin(2 * kOmega * t); };
  double z = 0.0;
  std::vector<double> path;
  for (int i = 0; i <= 3 * 60 + 30; ++i) {
    const double t = i * dt;
    z += speed(t) * dt;
    path.push_back(z);
    if (i <= 3 * 60) tracker.observe(t, facing({0, 0.9, z}, 0.0), kOmega * t, kOmega);
  }
  RootForecast f;
  tracker.forecast(kOmega * 3.0, kOmega, 30, dt, f);
  const double short_m = path.back() - f.position_m(2, 29);
  EXPECT_NEAR(short_m, a * (0.25 * period * H + 0.5 * H * H), 0.01) << "a cycle's lag: " << a * (0.5 * period * H + 0.5 * H * H);
  EXPECT_NEAR(f.position_m(0, 29), 0.0, 1e-9) << "straight ahead";
}

/// The hand-made walker with a sway: 0.1 sin(phi) m/s to the left (root_walker_model's
/// other channels), over 32 phases.
std::shared_ptr<const Model> swaying_model() {
  auto m = std::make_shared<Model>(*test::root_walker_model());
  RootModel& r = *m->root_motion;
  for (auto& b : r.bases) {
    Eigen::MatrixXd fine(32, kRootMotionChannels);
    for (int c = 0; c < 32; ++c) fine.row(c) = b.row(0);
    b = fine;
  }
  for (int c = 0; c < 32; ++c) r.bases[0](c, 1) = 0.1 * std::sin(2.0 * kPi * c / 32);
  m->omega_min = m->omega_max = kOmega;
  return m;
}

TEST(RootTracker, APersonWhoSwaysTwiceAsMuchAsTheModelIsForecastSo) {
  RootTracker tracker(swaying_model(), RootTrackerConfig{});
  // Along +Z at the model's 1.5 m/s, swaying 0.2 sin(phi) m/s at phase phi = omega t.
  Eigen::Vector3d x(0, 0.9, 0);
  const double dt = 1.0 / kRateHz;
  std::vector<Eigen::Vector3d> path;
  for (int i = 0; i < 10 * 60 + 31; ++i) {
    const double t = i * dt;
    x += Eigen::Vector3d(0.2 * std::sin(kOmega * t), 0, 1.5) * dt;
    path.push_back(x);
    if (i <= 10 * 60) tracker.observe(t, facing(x, 0.0), kOmega * t, kOmega);
  }
  RootForecast f;
  tracker.forecast(kOmega * 10.0, kOmega, 30, dt, f);
  double worst_m = 0.0;
  for (int k = 1; k <= 30; ++k) worst_m = std::max(worst_m, (f.position_m.col(k - 1) - path[static_cast<size_t>(600 + k)]).norm());
  EXPECT_LT(worst_m, 0.004) << "the person's own sway (the model's would miss by up to 3 cm)";
  EXPECT_LT(f.position_sd_m(29), 0.01) << "a steady walk is known to within a centimetre";
}

TEST(RootTracker, TheModelsSwingIsNotExtrapolatedBeyondTheCadencesItWasTrainedOn) {
  // A bob of 2 cm at 6 rad/s that grows with the cadence squared (r is quadratic in it),
  // trained on trials at 5 and 7 rad/s.
  auto m = std::make_shared<Model>(*swaying_model());
  RootModel& r = *m->root_motion;
  for (int c = 0; c < 32; ++c) r.bases[2](c, 3) = 0.02 / 36.0 * std::cos(2.0 * 2.0 * kPi * c / 32);
  m->omega_min = 5.0, m->omega_max = 7.0;
  const RootTracker tracker(m, RootTrackerConfig{});
  const auto bob_m = [&](double omega) {  // half the height's range over a cycle, without a pose
    RootForecast f;
    tracker.forecast(0.0, omega, 90, 1.0 / kRateHz, f);
    return 0.5 * (f.position_m.row(1).maxCoeff() - f.position_m.row(1).minCoeff());
  };
  EXPECT_NEAR(bob_m(6.0), 0.02, 1e-3) << "inside the trained cadences";
  EXPECT_NEAR(bob_m(10.0), 0.02 * 49.0 / 36.0, 1e-3) << "at 10 rad/s, the bob at 7 (extrapolated: 5.6 cm)";
  EXPECT_NEAR(bob_m(3.0), 0.02 * 25.0 / 36.0, 1e-3) << "at 3 rad/s, the bob at 5";
}

/// The hand-made walker whose pelvis swings in yaw: 60 cos(phi) deg/s, 10 deg either way at
/// the cadence (root_walker_model's other channels), over 32 phases.
std::shared_ptr<const Model> yawing_model() {
  auto m = std::make_shared<Model>(*swaying_model());
  RootModel& r = *m->root_motion;
  for (int c = 0; c < 32; ++c) r.bases[0](c, 1) = 0.0, r.bases[0](c, 2) = 60.0 * std::cos(2.0 * kPi * c / 32);
  return m;
}

TEST(RootTracker, ThePelvisYawSwingDoesNotBendThePathWhileNoTurnIsKnown) {
  // Less than a cycle (0.4 s of a 1.05 s period) of a straight walk along +Z whose pelvis
  // swings as the model says: no turn is known yet, the travel holds its direction, and
  // the heading swings once the hindcasts have shown the model's swing (7).
  RootTracker tracker(yawing_model(), RootTrackerConfig{});
  const double dt = 1.0 / kRateHz, amplitude_rad = 60.0 / kOmega * kPi / 180.0;
  double t = 0.0;  // the latest pose's time
  RootForecast f;
  auto walk_to = [&](int frames) {
    for (int i = 0; i < frames; ++i) {
      t = i * dt;
      tracker.observe(t, facing({0, 0.9, 1.5 * t}, amplitude_rad * std::sin(kOmega * t)), kOmega * t, kOmega);
    }
    tracker.forecast(kOmega * t, kOmega, 30, dt, f);
  };
  walk_to(12);  // 0.2 s: before any hindcast, no swing is forecast
  EXPECT_NEAR(f.heading_rad(14) - f.heading_rad(0), 0.0, 1e-12) << "a swing no hindcast has shown";
  tracker.reset();
  walk_to(24);
  const Eigen::Vector3d first = f.position_m.col(0), along = (f.position_m.col(29) - first).normalized();
  double bend_m = 0.0;
  for (int k = 1; k < 30; ++k) {
    const Eigen::Vector3d off = f.position_m.col(k) - first;
    bend_m = std::max(bend_m, (off - off.dot(along) * along).norm());
  }
  EXPECT_LT(bend_m, 1e-9) << "the path bent with the pelvis (a swing of 10 deg bends it by centimetres)";
  const double swung_rad = std::remainder(f.heading_rad(14) - f.heading_rad(0), 2 * kPi);
  EXPECT_GT(std::abs(swung_rad), 0.5 * amplitude_rad) << "the heading itself swings";
}

/// The 0.5 s heading forecast's misses over the last second of `seconds` of a straight walk
/// along +Z at the cadence whose pelvis turns to heading(t) (rad), on the yawing model (its
/// swing is 10 deg at the cadence): the worst and the mean, and holding the heading's mean.
struct HeadingMisses {
  double worst_rad = 0.0, mean_rad = 0.0, held_mean_rad = 0.0;
};
template <typename Heading>
HeadingMisses heading_misses(Heading heading, int seconds) {
  RootTracker tracker(yawing_model(), RootTrackerConfig{});
  const double dt = 1.0 / kRateHz;
  HeadingMisses m;
  RootForecast f;
  for (int i = 0; i < seconds * 60; ++i) {
    const double t = i * dt;
    tracker.observe(t, facing({0, 0.9, 1.5 * t}, heading(t)), kOmega * t, kOmega);
    if (i < (seconds - 1) * 60) continue;
    tracker.forecast(kOmega * t, kOmega, 30, dt, f);
    const double miss = std::abs(f.heading_rad(29) - heading(t + 0.5));
    m.worst_rad = std::max(m.worst_rad, miss);
    m.mean_rad += miss / 60;
    m.held_mean_rad += std::abs(heading(t) - heading(t + 0.5)) / 60;
  }
  return m;
}

double worst_heading_miss_rad(double amplitude_rad) {
  return heading_misses([&](double t) { return amplitude_rad * std::sin(kOmega * t); }, 6).worst_rad;
}

TEST(RootTracker, APelvisThatSwingsAsTheModelSaysIsForecastSwingingAndOneThatDoesNotIsHeld) {
  const double model_rad = 60.0 / kOmega * kPi / 180.0;  // 10 deg
  EXPECT_LT(worst_heading_miss_rad(model_rad), 0.1 * model_rad) << "the model's swing, kept: it forecasts well";
  EXPECT_LT(worst_heading_miss_rad(0.0), 0.1 * model_rad) << "a pelvis that keeps still is held";
}

TEST(RootTracker, APelvisThatWandersOutOfStepIsForecastAtItsMeanHeadingNotHeldWhereItIs) {
  // The pelvis turns 8 deg either way at 2.7 times the cadence, where the model says it
  // swings at the cadence: neither its deviation now nor the model's swing says where it
  // will be 0.5 s on (the deviation's correlation over 0.5 s is cos(2.7 omega 0.5) = -0.24),
  // so the hindcasts weigh both at 0 (7) and the forecast is the cycle's average heading.
  // Holding the heading misses by about 1.6x as much.
  const double nu = 2.7 * kOmega, amplitude_rad = 8.0 * kPi / 180.0;
  const HeadingMisses m = heading_misses([&](double t) { return amplitude_rad * std::sin(nu * t); }, 8);
  EXPECT_LT(m.mean_rad, 0.75 * m.held_mean_rad) << "mean miss " << m.mean_rad << " rad, held " << m.held_mean_rad;
}

TEST(RootTracker, TheStatedStdCoversAWalkWhoseSpeedWanders) {
  RootTracker tracker(test::root_walker_model(), RootTrackerConfig{});
  std::mt19937 rng(3);
  std::normal_distribution<double> z;
  const double dt = 1.0 / kRateHz;
  std::vector<Eigen::Vector3d> path;
  std::vector<double> heading;
  Eigen::Vector3d x(0, 0.9, 0);
  double speed = 1.5, psi = 0.0, turn = 0.0;
  for (int i = 0; i < 60 * 60; ++i) {  // a minute: speed and turn rate wander as Ornstein-Uhlenbeck processes
    speed += (1.5 - speed) * dt / 2.0 + 0.3 * std::sqrt(dt) * z(rng);
    turn += -turn * dt / 1.0 + 0.5 * std::sqrt(dt) * z(rng);
    psi += turn * dt;
    x += speed * dt * Eigen::Vector3d(std::sin(psi), 0, std::cos(psi));
    path.push_back(x);
    heading.push_back(psi);
  }
  RootForecast f;
  int inside = 0, inside_heading = 0, counted = 0;
  for (size_t i = 0; i + 30 < path.size(); ++i) {
    tracker.observe(i * dt, facing(path[i], heading[i]), 0.0, kOmega);
    if (i < 5 * 60) continue;  // the first 5 s: settling
    tracker.forecast(0.0, kOmega, 30, dt, f);
    const Eigen::Vector3d miss = f.position_m.col(29) - path[i + 30];
    inside += (std::abs(miss.x()) <= 2 * f.position_sd_m(29)) + (std::abs(miss.z()) <= 2 * f.position_sd_m(29));
    inside_heading += std::abs(std::remainder(f.heading_rad(29) - heading[i + 30], 2 * kPi)) <= 2 * f.heading_sd_rad(29);
    ++counted;
  }
  const double floor_cover = inside / (2.0 * counted), heading_cover = static_cast<double>(inside_heading) / counted;
  std::printf("0.5 s root forecast +-2 std covers %.1f %% of floor positions, %.1f %% of headings\n", 100 * floor_cover,
              100 * heading_cover);
  EXPECT_GT(floor_cover, 0.88);
  EXPECT_LT(floor_cover, 0.99);
  EXPECT_GT(heading_cover, 0.88);
  EXPECT_LT(heading_cover, 0.995);
}

TEST(RootTracker, AJumpToAnotherPlaceStartsTheHistoryAfreshThere) {
  RootTracker tracker(test::root_walker_model(), RootTrackerConfig{});
  RootPose last = walk(tracker, facing({0, 0.95, 0}, 0.0), 1.2, 0.0, 0.95, 0.0, 4.0);
  // Another take, 6 m away, facing back (one frame later): at 360 m/s, no walk.
  const RootPose there = facing({last.position_m.x() + 2.0, 0.95, last.position_m.z() - 5.6}, kPi);
  last = walk(tracker, there, 1.2, 0.0, 0.95, 4.0 + 1.0 / kRateHz, 4.6);
  RootForecast f;
  tracker.forecast(0.0, kOmega, 30, 1.0 / kRateHz, f);
  // 0.6 s of the new take, less than a cycle of the old one's: its own walk, along -Z at
  // 1.2 m/s (the jump inside the cycle's window would put the root metres off).
  const Eigen::Vector3d expected = last.position_m + Eigen::Vector3d(0, 0, -1.2 * 0.5);
  EXPECT_LT((f.position_m.col(29) - expected).norm(), 0.05) << f.position_m.col(29).transpose();
}

TEST(RootTracker, AGapLongerThanAFrameGivesNoStepAndAModelWithoutRootMotionIsRefused) {
  RootTracker tracker(test::root_walker_model(), RootTrackerConfig{});
  tracker.observe(0.0, facing({0, 0.9, 0}, 0.0), 0.0, kOmega);
  tracker.observe(1.0, facing({5, 0.9, 0}, 0.0), 0.0, kOmega);  // 1 s later, 5 m on: not a step of walking
  EXPECT_EQ(tracker.offsets(), Eigen::VectorXd::Zero(kRootMotionChannels));
  EXPECT_TRUE(tracker.has_pose());
  tracker.reset();
  EXPECT_FALSE(tracker.has_pose());
  try {
    RootTracker bad(std::make_shared<const Model>(), RootTrackerConfig{});
    FAIL() << "a model without root motion was tracked";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("has no root motion"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace phasecast::root_tracker_test
