// Data tests on the real CMU trials in PHASECAST_DATA/cmu (skipped when absent).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/QR>
#include <array>
#include <functional>
#include <numbers>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <random>
#include <nlohmann/json.hpp>

#include "data_support.h"
#include "phasecast/basis.h"
#include "phasecast/body_forecast.h"
#include "phasecast/root_motion.h"
#include "phasecast/estimator.h"
#include "phasecast/evaluation.h"
#include "phasecast/mocap.h"
#include "phasecast/model.h"
#include "phasecast/root_motion.h"
#include "phasecast/signal.h"
#include "phasecast/training.h"

namespace phasecast {
namespace {

using test::trial_path;

/// Run a command, return (exit status, stdout + stderr).
std::pair<int, std::string> run(const std::string& cmd) {
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen((cmd + " 2>&1").c_str(), "r"), pclose);
  std::string output;
  std::array<char, 4096> buf{};
  while (fgets(buf.data(), buf.size(), pipe.get())) output += buf.data();
  const int status = pclose(pipe.release());
  return {status, output};
}

std::vector<MotionClip> load(const std::vector<std::string>& names) {
  std::map<std::string, AsfSkeleton> skeletons;
  std::vector<MotionClip> clips;
  for (const auto& n : names) {
    const auto path = trial_path(n);
    const auto asf = default_asf_for(path);
    auto it = skeletons.find(asf.string());
    if (it == skeletons.end()) it = skeletons.emplace(asf.string(), parse_asf(asf)).first;
    clips.push_back(parse_amc(path, it->second));
  }
  return clips;
}

const std::vector<std::string> kOfflineTrain = {"08_02", "08_03", "08_04",
                                                "08_06", "08_08", "08_09"};
const std::vector<std::string> kOnlineTrain = {"08_02", "08_03", "08_04", "08_06",
                                               "08_08", "35_20", "35_21", "35_22"};

TEST(CmuData, EveryManifestFileParsesWithTheExpectedShape) {
  PHASECAST_REQUIRE_DATA();
  std::map<std::string, AsfSkeleton> skeletons;
  int amcs = 0;
  for (const auto& row : test::manifest()) {
    const auto path = test::cmu_dir() / row.subject / row.file;
    if (row.file.ends_with(".asf")) {
      const AsfSkeleton s = parse_asf(path);
      EXPECT_EQ(s.root_order.size(), 6u) << row.file;
      EXPECT_EQ(s.bones.size(), 30u) << row.file;
      skeletons.emplace(row.subject, s);
      continue;
    }
    ASSERT_TRUE(skeletons.count(row.subject)) << "manifest lists the ASF before its trials";
    const MotionClip c = parse_amc(path, skeletons.at(row.subject));
    ++amcs;
    EXPECT_EQ(c.frames(), row.frames_120hz) << row.file;
    EXPECT_EQ(c.joint_channels.size(), 56u) << row.file;
    EXPECT_EQ(c.joint_channels.front(), "lowerback.rx") << row.file;
    EXPECT_EQ(c.root.cols(), 6) << row.file;
    EXPECT_TRUE(c.joints.allFinite()) << row.file;
  }
  EXPECT_EQ(amcs, 42);
}

TEST(CmuData, OfflineSplitWithTwoStylesGivesWalkingPeriodsAndSmallReconstructionError) {
  PHASECAST_REQUIRE_DATA();
  TrainOptions o;
  o.styles = 2;
  TrainReport r;
  const Model m = train_model(load(kOfflineTrain), o, &r);
  ASSERT_EQ(m.training.size(), kOfflineTrain.size());
  for (const auto& t : r.trials) {
    EXPECT_TRUE(t.used) << t.name;
    EXPECT_GT(t.period_s, 0.85) << t.name;  // walks: about 1 s
    EXPECT_LT(t.period_s, 1.4) << t.name;
    EXPECT_LT(t.rmse_deg, 3.0) << t.name;
  }
  EXPECT_LT(r.map.objective_after, r.map.objective_before);
}

TEST(CmuData, OnlineSplitSeparatesWalksFromRunsAndIsDeterministic) {
  PHASECAST_REQUIRE_DATA();
  const auto clips = load(kOnlineTrain);
  TrainOptions o;  // J = 4
  TrainReport r;
  const Model m = train_model(clips, o, &r);
  for (const auto& t : r.trials) {
    ASSERT_TRUE(t.used) << t.name;
    if (t.name.starts_with("35_")) {
      EXPECT_NEAR(t.period_s, 0.73, 0.08) << t.name << " (run)";
    } else {
      EXPECT_GT(t.period_s, 0.85) << t.name << " (walk)";
      EXPECT_LT(t.period_s, 1.4) << t.name << " (walk)";
    }
    EXPECT_LT(t.rmse_deg, 3.0) << t.name;
  }
  EXPECT_EQ(encode_model(m), encode_model(train_model(clips, o))) << "same input, same bytes";
}

TEST(CmuData, KickAndCartwheelAreExcludedWalksAndRunsKept) {
  PHASECAST_REQUIRE_DATA();
  std::vector<std::string> names;
  for (const auto& row : test::manifest())
    if (row.file.ends_with(".amc")) names.push_back(row.file.substr(0, row.file.size() - 4));
  TrainOptions o;
  o.map_refinement = false;  // the exclusion is decided before the factorisation
  TrainReport r;
  train_model(load(names), o, &r);
  const auto rows = test::manifest();
  for (const auto& t : r.trials) {
    const bool periodic_label = t.name != "10_01" && t.name != "49_06";
    EXPECT_EQ(t.used, periodic_label)
        << t.name << ": " << t.excluded_because << " score " << t.period_score;
  }
}

// The shipped default model is what its documented command produces from this data.
/// The bytes of a file ("" if it cannot be read).
std::string file_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Train the shipped default model's command into `out`, with `env` before it (e.g. a
/// GLIBC_TUNABLES setting); returns the model file's bytes.
std::string train_default_model(const std::string& env, const std::filesystem::path& out) {
  const std::string cmd = env + " " + std::string(PHASECAST_CLI) + " --log-level warn train --styles 4 --list-base " +
                          test::cmu_dir().string() + " --list " + PHASECAST_SOURCE_DIR +
                          "/config/default-model.list --out " + out.string() + " > /dev/null";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::string bytes = file_bytes(out);
  std::filesystem::remove(out);
  return bytes;
}

/// Leave-one-subject-out: each trial's mean forward speed from a least-squares fit of the
/// other subjects' trials on the regressors `x(i)`; the rms and worst error (m/s).
std::pair<double, double> held_out_speed_error(const std::vector<std::string>& subject, const Eigen::VectorXd& speed,
                                               const std::function<Eigen::VectorXd(size_t)>& x) {
  double se = 0, worst = 0;
  for (size_t i = 0; i < subject.size(); ++i) {
    std::vector<size_t> others;
    for (size_t k = 0; k < subject.size(); ++k)
      if (subject[k] != subject[i]) others.push_back(k);
    Eigen::MatrixXd X(static_cast<Eigen::Index>(others.size()), x(0).size());
    Eigen::VectorXd y(X.rows());
    for (size_t r = 0; r < others.size(); ++r) {
      X.row(static_cast<Eigen::Index>(r)) = x(others[r]).transpose();
      y(static_cast<Eigen::Index>(r)) = speed(static_cast<Eigen::Index>(others[r]));
    }
    const double e = x(i).dot(X.colPivHouseholderQr().solve(y)) - speed(static_cast<Eigen::Index>(i));
    se += e * e;
    worst = std::max(worst, std::abs(e));
  }
  return {std::sqrt(se / static_cast<double>(subject.size())), worst};
}

// Docs' figures (docs/decisions.md, the root model's regressors):
// `phasecast_data_tests --gtest_filter='CmuData.RootSpeed*'`.
TEST(CmuData, RootSpeedOfPeopleNeverSeenFollowsTheCadenceNotTheStyle) {
  PHASECAST_REQUIRE_DATA();
  const Model model = load_model(std::filesystem::path(PHASECAST_SOURCE_DIR) / "config/default.pcm");
  ASSERT_TRUE(model.root_motion);
  std::map<std::string, AsfSkeleton> asfs;
  std::vector<std::string> subject;
  Eigen::VectorXd speed(static_cast<Eigen::Index>(model.training.size()));
  for (size_t i = 0; i < model.training.size(); ++i) {
    const std::string& trial = model.training[i].trial;
    subject.push_back(trial.substr(0, trial.find('_')));
    const auto path = test::trial_path(trial);
    auto it = asfs.find(subject.back());
    if (it == asfs.end()) it = asfs.emplace(subject.back(), parse_asf(default_asf_for(path))).first;
    const MotionClip clip = parse_amc(path, it->second);
    speed(static_cast<Eigen::Index>(i)) =
        root_motion(*clip.skeleton, model.root_motion->frame, skeleton_frames(clip), clip.rate_hz).col(1).mean();
  }
  const auto by_style = held_out_speed_error(subject, speed, [&](size_t i) {
    Eigen::VectorXd x(1 + model.style_count());
    x << 1.0, model.training[i].style;
    return x;
  });
  const auto by_linear_cadence = held_out_speed_error(subject, speed, [&](size_t i) {
    return Eigen::Vector2d(1.0, 2.0 * std::numbers::pi / model.training[i].period_s).eval();
  });
  const auto by_cadence = held_out_speed_error(subject, speed, [&](size_t i) {
    const double omega = 2.0 * std::numbers::pi / model.training[i].period_s;
    return Eigen::Vector3d(1.0, omega, omega * omega).eval();
  });
  std::cout << model.training.size() << " trials, " << speed.minCoeff() << "-" << speed.maxCoeff()
            << " m/s; a held-out subject's speed from [1, w]: rms " << by_style.first << " m/s, worst " << by_style.second
            << "; from [1, omega]: rms " << by_linear_cadence.first << ", worst " << by_linear_cadence.second
            << "; from [1, omega, omega^2]: rms " << by_cadence.first << ", worst " << by_cadence.second << "\n";
  EXPECT_LT(by_cadence.first, 0.3);  // 0.23 measured
  EXPECT_LT(by_cadence.first, 0.5 * by_style.first);
}

TEST(CmuData, ShippedDefaultModelIsReproducedByItsCommandOnAnyCpu) {
  PHASECAST_REQUIRE_DATA();
  const std::filesystem::path shipped = std::filesystem::path(PHASECAST_SOURCE_DIR) / "config/default.pcm";
  ASSERT_TRUE(std::filesystem::exists(shipped)) << shipped;
  const auto out = std::filesystem::temp_directory_path() / ("phasecast_default_" + std::to_string(::getpid()) + ".pcm");
  // Training's arithmetic is the same on every x86-64 CPU (lib/src/portable_math.h), so
  // the retrained model is the shipped one byte for byte, here and with the C library
  // told to use its builds for CPUs without FMA and AVX2 (its exp, log, sin and cos
  // differ in the last bits from its FMA builds: with them the model's bytes did).
  const std::string here = train_default_model("", out);
  const std::string no_fma = train_default_model("GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA", out);
  ASSERT_FALSE(here.empty());
  EXPECT_TRUE(here == file_bytes(shipped)) << "config/default.pcm is not what its command trains (README, 'Train on "
                                              "your own data', has the command that remakes it)";
  EXPECT_TRUE(here == no_fma) << "training depends on the CPU's FMA/AVX2";
}

TEST(CmuData, TrainCliReportsBadInputWithFileAndLine) {
  PHASECAST_REQUIRE_DATA();
  const auto dir =
      std::filesystem::temp_directory_path() / ("phasecast_bad_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(test::cmu_dir() / "08/08.asf", dir / "08.asf");
  {
    std::ifstream in(trial_path("08_01"));
    std::ofstream out(dir / "08_01.amc");
    std::string line;
    for (int n = 1; std::getline(in, line); ++n)
      out << (n == 40 ? "rtibia 59.3 oops" : line) << '\n';
  }
  const auto [status, output] = run(std::string(PHASECAST_CLI) + " train --out " +
                                    (dir / "m.pcm").string() + " " + (dir / "08_01.amc").string());
  std::filesystem::remove_all(dir);
  EXPECT_NE(status, 0);
  EXPECT_NE(output.find("08_01.amc:40: bone 'rtibia': expected 1 values, got 2"), std::string::npos)
      << output;
}

// ------------------------------------------------------------------ forecasting accuracy
// The figures of README.md, "Headline figures", and docs/decisions.md, asserted with
// margins around the measured level.

std::shared_ptr<const Model> trained(const std::vector<std::string>& names, int styles) {
  static std::map<std::pair<std::vector<std::string>, int>, std::shared_ptr<const Model>> cache;
  auto& m = cache[{names, styles}];
  if (!m) {
    TrainOptions o;
    o.styles = styles;
    m = std::make_shared<const Model>(train_model(load(names), o));
  }
  return m;
}

std::vector<Segment> segments(const Model& m, const std::vector<std::string>& names) {
  std::vector<Segment> out;
  for (const auto& c : load(names))
    out.push_back({c.name, resample(joints_in_layout(c, m.channels), c.rate_hz, m.rate_hz), {}});
  return out;
}

const std::vector<std::string> kOnlineTest = {"08_09", "35_18", "08_10"};

TEST(CmuForecast, PaperOnlineProtocolBeatsZeroVelocityAndRecoversAfterEachSwitch) {
  PHASECAST_REQUIRE_DATA();
  const auto model = trained(kOnlineTrain, 4);
  const EstimatorConfig cfg = EstimatorConfig::preset(Preset::kProduct);
  const EvalResult r = evaluate_online(model, segments(*model, kOnlineTest), cfg);
  const auto& all = r.overall;
  EXPECT_LT(all.model.rmse_all(30), 5.0) << "pooled 0.5 s RMSE (measured: 4.34)";
  EXPECT_LT(all.model.rmse_all(6), 4.0) << "pooled 0.1 s RMSE (measured: 3.52)";
  EXPECT_GT(all.coverage_2std, 0.90);
  EXPECT_LT(all.coverage_2std, 0.98);
  for (const auto& s : r.segments) {
    EXPECT_LT(s.model.rmse_all(30), 0.4 * s.baselines.at("zero_velocity").rmse_all(30)) << s.name;
    EXPECT_LT(s.model.rmse_all(30), s.baselines.at("average_model").rmse_all(30)) << s.name;
  }
  // After each switch, within 10 % of the same trial played alone.
  for (size_t i = 1; i < r.segments.size(); ++i) {
    const EvalResult alone = evaluate_online(model, segments(*model, {kOnlineTest[i]}), cfg);
    EXPECT_LT(r.segments[i].model.rmse_all(30), 1.1 * alone.segments[0].model.rmse_all(30))
        << kOnlineTest[i];
  }
  // 08_09 alone misses 5.0 (measured: 5.67). Its own other cycles, read in
  // hindsight at the phase the filter reached, foretell it no better than 5.0 either
  // (measured: 5.08): its arms change from one cycle to the next.
  EvalOptions bounds;
  bounds.hindsight_bounds = true;
  const EvalResult first = evaluate_online(model, segments(*model, {kOnlineTest[0]}), cfg, bounds);
  const double others = first.overall.bounds.at("own_other_cycles_reached_phase").rmse_all(30);
  EXPECT_GT(others, 4.8) << "08_09's other cycles (measured: 5.08)";
  EXPECT_LT(first.overall.model.rmse_all(30), 1.2 * others) << "08_09 alone (measured: 5.67)";
}

TEST(CmuForecast, PaperOfflineProtocolPredictsOpenLoopWithin3Point5Degrees) {
  PHASECAST_REQUIRE_DATA();
  const auto model = trained(kOfflineTrain, 2);
  const EvalResult r = evaluate_offline(model, segments(*model, {"08_01", "08_10"}),
                                        EstimatorConfig::preset(Preset::kProduct), 1.67);
  ASSERT_EQ(r.segments.size(), 2u);
  for (const auto& s : r.segments) {
    EXPECT_LT(s.model.mean_rmse_body(), 3.5) << s.name << " (measured: 3.14, 3.13)";
    EXPECT_GT(s.coverage_2std, 0.90) << s.name;
    EXPECT_LT(s.coverage_2std, 0.98) << s.name;
  }
  EXPECT_LT(r.segments[1].model.mean_rmse_all(), 3.5) << "08_10 on all 56 channels (measured: 3.28)";
}

TEST(CmuForecast, PaperPresetRunsThroughTheSameEvaluation) {
  PHASECAST_REQUIRE_DATA();
  const auto model = trained(kOnlineTrain, 4);
  const EvalResult paper = evaluate_online(model, segments(*model, kOnlineTest),
                                           EstimatorConfig::preset(Preset::kPaper));
  const EvalResult product = evaluate_online(model, segments(*model, kOnlineTest),
                                             EstimatorConfig::preset(Preset::kProduct));
  // docs/algorithm.md, section 4: the paper as written does not beat zero velocity here; ours does.
  EXPECT_GT(paper.overall.model.rmse_all(30), 1.5 * product.overall.model.rmse_all(30));
}

TEST(CmuForecast, UnseenPeopleAreForecastWellBelowZeroVelocity) {
  PHASECAST_REQUIRE_DATA();
  std::vector<std::string> train, held_out;
  for (const auto& row : test::manifest()) {
    if (!row.file.ends_with(".amc") ||
        (row.label != "walk" && row.label != "slow walk" && row.label != "run"))
      continue;
    const std::string name = row.file.substr(0, row.file.size() - 4);
    (row.subject == "02" || row.subject == "12" || row.subject == "38" ? held_out : train)
        .push_back(name);
  }
  const auto model = trained(train, 4);
  double ratio_sum = 0.0;
  for (const auto& name : held_out) {
    const EvalResult r =
        evaluate_online(model, segments(*model, {name}), EstimatorConfig::preset(Preset::kProduct));
    const double ratio =
        r.overall.baselines.at("zero_velocity").rmse_all(30) / r.overall.model.rmse_all(30);
    EXPECT_GT(ratio, 2.0) << name << " (measured: 2.40-4.21; target 2.5)";
    ratio_sum += ratio;
  }
  EXPECT_GT(ratio_sum / static_cast<double>(held_out.size()), 2.6) << "mean ratio (measured: 3.18)";
}

/// The held-out subjects of UnseenPeopleAreForecastWellBelowZeroVelocity, and the rest.
std::pair<std::vector<std::string>, std::vector<std::string>> unseen_split() {
  std::vector<std::string> train, held_out;
  for (const auto& row : test::manifest()) {
    if (!row.file.ends_with(".amc") || (row.label != "walk" && row.label != "slow walk" && row.label != "run")) continue;
    const std::string name = row.file.substr(0, row.file.size() - 4);
    (row.subject == "02" || row.subject == "12" || row.subject == "38" ? held_out : train).push_back(name);
  }
  return {train, held_out};
}

TEST(CmuForecast3D, UnseenPeoplesBodiesAreForecastInMetresWithAnHonestStd) {
  PHASECAST_REQUIRE_DATA();
  const auto [train, held_out] = unseen_split();
  const auto model = trained(train, 4);
  BodyTable all;
  double model_mm = 0.0, rigid_mm = 0.0;  // global MPJPE at 0.5 s, summed over trials
  for (const auto& clip : load(held_out)) {
    std::string why;
    const Segment segment = segment_of(clip, *model, 0.0, &why);
    ASSERT_EQ(why, "") << clip.name;
    // The truth the eval scores against is the whole skeleton's kinematics of the file.
    BodyForecaster body(*model, clip.skeleton);
    const Eigen::MatrixXd values = resample(skeleton_frames(clip), clip.rate_hz, model->rate_hz);
    SkeletonPose whole(*clip.skeleton);
    Eigen::Matrix3Xd placed;
    for (Eigen::Index t = 0; t < segment.frames.rows(); t += 17) {
      forward_kinematics(*clip.skeleton, values.row(t).transpose(), whole);
      body.place(segment.frames.row(t).transpose(), root_pose_row(segment.root_poses, t), placed);
      ASSERT_LT((placed - whole.positions_m).cwiseAbs().maxCoeff(), 1e-6) << clip.name << " frame " << t;
    }
    const EvalResult r = evaluate_online(model, {segment}, EstimatorConfig::preset(Preset::kProduct));
    for (const auto& [name, table] : r.overall.body)
      std::printf("%s %s: global %.0f mm, root-relative %.0f mm, root %.0f mm, heading %.1f deg\n", clip.name.c_str(),
                  name.c_str(), table.global_mm(30), table.relative_mm(30), table.root_mm(30), table.heading_deg(30));
    // Against the stronger of the two rigid baselines: the height held.
    const BodyTable &m = r.overall.body.at("model"), &rigid = r.overall.body.at("floor_root_velocity");
    EXPECT_LT(m.global_mm(30), rigid.global_mm(30)) << clip.name << " (measured: 0.21-0.50x)";
    EXPECT_LT(m.relative_mm(30), 0.35 * r.overall.body.at("zero_velocity").relative_mm(30)) << clip.name;
    model_mm += m.global_mm(30);
    rigid_mm += rigid.global_mm(30);
    all.add(m);
  }
  std::printf("+-2 std covers %.1f %% of the joints' coordinates; global MPJPE %.2fx the rigid pose's\n",
              100 * all.coverage(), model_mm / rigid_mm);
  EXPECT_LT(model_mm / rigid_mm, 0.45) << "mean over trials (measured: 0.37)";
  EXPECT_GT(all.coverage(), 0.90);
  EXPECT_LT(all.coverage(), 0.99);
}

// Needs no data: the shipped model is in the repository.
TEST(CmuForecast, APersonWhoStopsIsHeldAndWalkingAgainIsReacquired) {
  // 12_01's walk, then 3 s standing at its last pose, then the walk again, on the
  // shipped model. Standing: the forecasts must hold the pose, not walk on. Walking
  // again: the track must be re-acquired quickly, not keep what it learned standing.
  PHASECAST_REQUIRE_DATA();
  const auto model = std::make_shared<const Model>(
      load_model(std::filesystem::path(PHASECAST_SOURCE_DIR) / "config" / "default.pcm"));
  const Eigen::MatrixXd walk = segments(*model, {"12_01"})[0].frames;
  const int W = static_cast<int>(walk.rows()), S = 180, N = 30;
  Eigen::MatrixXd y(2 * W + S, walk.cols());
  y.topRows(W) = walk;
  y.middleRows(W, S) = walk.row(W - 1).replicate(S, 1);
  y.bottomRows(W) = walk;
  const auto table = std::make_shared<const BasisTable>(*model);
  Estimator est(model, table, EstimatorConfig::preset(Preset::kProduct));
  Forecast f;
  double se_still = 0, se_again = 0, se_again_zero = 0;
  int n_still = 0, n_again = 0;
  for (int t = 0; t + N < y.rows(); ++t) {
    est.update(t / model->rate_hz, y.row(t).transpose());
    est.forecast(N, 1.0 / model->rate_hz, f);
    const Eigen::VectorXd truth = y.row(t + N).transpose();
    const double e2 = (f.mean.col(N - 1).cast<double>() - truth).squaredNorm() / truth.size();
    if (t >= W + 90 && t + N < W + S) {  // 1.5 s after the stop, horizon still standing
      se_still += e2;
      ++n_still;
    }
    if (t >= W + S + 12 && t < W + S + 60) {  // 0.2-1.0 s after walking again
      se_again += e2;
      se_again_zero += (y.row(t).transpose() - truth).squaredNorm() / truth.size();
      ++n_again;
    }
  }
  const double still = std::sqrt(se_still / n_still), again = std::sqrt(se_again / n_again),
               again_zero = std::sqrt(se_again_zero / n_again);
  EXPECT_LT(still, 0.5) << "deg, standing (measured: 0.0; the forecasts walked on at 8-9 deg)";
  EXPECT_LT(again, 8.0) << "deg, 0.2-1.0 s after walking again (measured: 5.3; 14.6 when the relock "
                           "kept the stand's style)";
  EXPECT_LT(again, 0.6 * again_zero) << "zero velocity " << again_zero;
}

TEST(CmuForecast, APersonSlowerThanAnyoneInTrainingKeepsLock) {
  // 12_01 played at 0.6x its speed: a cycle of 2.2 s, slower than the shipped model's
  // slowest training trial (1.34 s). The relock re-acquired it on the training's speeds
  // and the filter drifted back down, 34 times, `lost` 94 % of the time, at 7.4 deg.
  PHASECAST_REQUIRE_DATA();
  const auto model = std::make_shared<const Model>(
      load_model(std::filesystem::path(PHASECAST_SOURCE_DIR) / "config" / "default.pcm"));
  const MotionClip clip = load({"12_01"})[0];
  const Eigen::MatrixXd y =
      resample(joints_in_layout(clip, model->channels), 0.6 * clip.rate_hz, model->rate_hz);
  const auto table = std::make_shared<const BasisTable>(*model);
  Estimator est(model, table, EstimatorConfig::preset(Preset::kProduct));
  Forecast f;
  const int N = 30;
  double se = 0, se_zero = 0;
  int n = 0, reinits = 0, lost = 0;
  for (int t = 0; t + N < y.rows(); ++t) {
    const UpdateResult r = est.update(t / model->rate_hz, y.row(t).transpose());
    reinits += r.relocked || r.change ? 1 : 0;
    if (t < 12) continue;
    est.forecast(N, 1.0 / model->rate_hz, f);
    const Eigen::VectorXd truth = y.row(t + N).transpose();
    se += (f.mean.col(N - 1).cast<double>() - truth).squaredNorm() / truth.size();
    se_zero += (y.row(t).transpose() - truth).squaredNorm() / truth.size();
    lost += est.status() == TrackStatus::kLost ? 1 : 0;
    ++n;
  }
  EXPECT_LE(reinits, 6) << "(measured: 4)";
  EXPECT_LT(lost, n / 4) << "frames lost of " << n << " (measured: 9 %)";
  EXPECT_LT(std::sqrt(se / n), 0.5 * std::sqrt(se_zero / n))
      << "deg at 0.5 s (measured: 3.93, zero velocity 10.99)";
}

TEST(CmuForecast, MotionsNoStyleDescribesKeepTheirForecastsBounded) {
  // The cartwheel 49_06, the kick 10_01, and the walk 08_09 with every joint drifting (a
  // random walk of 3 deg per frame), on the shipped model. The robust weights and the
  // adapted R change from frame to frame there; the offsets' elimination has to stay a
  // least-squares problem whatever they do. Solved as b substituted into the style's
  // equations (not symmetric), the cartwheel ran |w| up to 1e6 and its 0.5 s error to
  // 2344 deg (on the paper's on-line split's model, |w| to 1e10; the drifting walk to
  // 1e19). The forecasts may be poor on these; they must stay near zero velocity's error
  // and in the range of the angles seen.
  PHASECAST_REQUIRE_DATA();
  const auto model = std::make_shared<const Model>(
      load_model(std::filesystem::path(PHASECAST_SOURCE_DIR) / "config" / "default.pcm"));
  const auto table = std::make_shared<const BasisTable>(*model);
  std::vector<Segment> cases = segments(*model, {"49_06", "10_01", "08_09"});
  std::mt19937 rng(1);
  std::normal_distribution<double> step(0.0, 3.0);
  Eigen::RowVectorXd drift = Eigen::RowVectorXd::Zero(cases[2].frames.cols());
  for (Eigen::Index t = 0; t < cases[2].frames.rows(); ++t) {
    for (Eigen::Index d = 0; d < drift.size(); ++d) drift(d) += step(rng);
    cases[2].frames.row(t) += drift;
  }
  const double max_ratio[] = {1.5, 1.2, 2.0};  // against zero velocity (measured: 1.06, 0.99)
  const int N = 30;
  for (std::size_t c = 0; c < cases.size(); ++c) {
    const Eigen::MatrixXd& y = cases[c].frames;
    Estimator est(model, table, EstimatorConfig::preset(Preset::kProduct));
    Forecast f;
    double se = 0, se_zero = 0, seen = 0, worst = 0, style = 0;
    int n = 0;
    for (int t = 0; t + N < y.rows(); ++t) {
      est.update(t / model->rate_hz, y.row(t).transpose());
      est.forecast(N, 1.0 / model->rate_hz, f);
      ASSERT_TRUE(f.mean.allFinite() && f.std.allFinite()) << cases[c].name << " frame " << t;
      seen = std::max(seen, y.row(t).cwiseAbs().maxCoeff());  // the largest angle so far
      worst = std::max(worst, static_cast<double>(f.mean.cwiseAbs().maxCoeff()));
      style = std::max(style, est.style().norm());
      if (t < 12) continue;
      const Eigen::VectorXd truth = y.row(t + N).transpose();
      se += (f.mean.col(N - 1).cast<double>() - truth).squaredNorm() / truth.size();
      se_zero += (y.row(t).transpose() - truth).squaredNorm() / truth.size();
      ++n;
    }
    EXPECT_LT(std::sqrt(se / n), max_ratio[c] * std::sqrt(se_zero / n))
        << cases[c].name << ": 0.5 s RMSE against zero velocity's " << std::sqrt(se_zero / n) << " deg";
    EXPECT_LT(worst, 2.0 * seen) << cases[c].name << ": largest forecast, deg";
    EXPECT_LT(style, 10.0 * model->mean_style.norm()) << cases[c].name << ": largest |w|";
  }
}

TEST(Cli, InspectJsonHoldsTheWholeShippedModel) {
  const std::string model = std::string(PHASECAST_SOURCE_DIR) + "/config/default.pcm";
  const auto [status, output] = run(std::string(PHASECAST_CLI) + " inspect --json " + model);
  ASSERT_EQ(status, 0) << output;
  const auto j = nlohmann::json::parse(output);
  EXPECT_EQ(j.at("format_version"), 1);
  EXPECT_EQ(j.at("channels").size(), 56u);
  EXPECT_EQ(j.at("channels")[0], "lowerback.rx");
  EXPECT_EQ(j.at("styles"), 4);
  EXPECT_EQ(j.at("phases"), 64);
  EXPECT_EQ(j.at("rate_hz"), 60.0);
  EXPECT_EQ(j.at("bases").size(), 4u);
  EXPECT_EQ(j.at("training").size(), 40u);
  EXPECT_EQ(j.at("r_deg2").size(), 56u);
  EXPECT_GT(j.at("q_phase_rad2_per_s").get<double>(), 0.0);
  const auto range = j.at("omega_range_rad_per_s");
  EXPECT_LT(range[0].get<double>(), range[1].get<double>());
  EXPECT_EQ(j.at("training")[0].at("posture_deg").size(), 56u);
  const auto& root = j.at("root_motion");
  EXPECT_EQ(root.at("body_root"), "root");
  EXPECT_EQ(root.at("bases_shape"), nlohmann::json::array({3, 64, 6})) << "rho_0, and over the cadence and its square";
  EXPECT_GT(root.at("forward_local")[2].get<double>(), 0.99) << "CMU's root faces its +Z";
  const auto [text_status, text] = run(std::string(PHASECAST_CLI) + " inspect " + model);
  EXPECT_EQ(text_status, 0);
  EXPECT_NE(text.find("J = 4 styles, D = 56 channels"), std::string::npos) << text;
  EXPECT_NE(text.find("root motion: body root root"), std::string::npos) << text;
}

TEST(Cli, CorruptModelFileIsAClearErrorNotACrash) {
  const auto path = std::filesystem::temp_directory_path() /
                    ("phasecast_corrupt_" + std::to_string(::getpid()) + ".pcm");
  {
    std::ifstream in(std::string(PHASECAST_SOURCE_DIR) + "/config/default.pcm", std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    bytes.resize(bytes.size() / 3);
    std::ofstream(path, std::ios::binary) << bytes;
  }
  const auto [status, output] = run(std::string(PHASECAST_CLI) + " inspect " + path.string());
  std::filesystem::remove(path);
  EXPECT_EQ(WEXITSTATUS(status), 1) << output;
  EXPECT_NE(output.find("is truncated"), std::string::npos) << output;
}

}  // namespace
}  // namespace phasecast
