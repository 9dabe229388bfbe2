// The CLI tools against a real phasecastd: synth, replay, listen (and eval beside them).
#include <nlohmann/json.hpp>

#include <sstream>

#include "daemon_fixture.h"
#include "data_support.h"
#include "phasecast/body_forecast.h"
#include "phasecast/evaluation.h"
#include "phasecast/mocap.h"
#include "phasecast/root_motion.h"

namespace phasecast::test {
namespace {

nlohmann::json read_json(const std::filesystem::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// Until the daemon's forecast socket has `n` clients through their handshake (bounded:
/// 30 s), and a moment for a new one's subscription to follow: a fixed sleep let a loaded
/// machine's replay start before a sanitized listener had subscribed.
void wait_for_subscribers(DaemonProcess& d, std::uint64_t n) {
  for (int i = 0; i < 300; ++i) {
    const auto c = d.status().connections;
    if (const auto it = c.find("forecast"); (it == c.end() ? 0 : it->second) == n) break;
    std::this_thread::sleep_for(100ms);
  }
  std::this_thread::sleep_for(300ms);
}

TEST(Tools, SynthReplayListenAndReplayOfTheRecording) {
  TempDir dir;
  DaemonProcess d(dir);
  const auto rec = dir / "walk.rec";
  ASSERT_EQ(run({PHASECAST_CLI, "synth", "--model", kDefaultModel.string(), "--style", "08_02",
                 "--duration", "6", "--noise", "0.5", "--drop", "0.05", "--out", rec.string()},
                dir / "synth.log"),
            0)
      << slurp(dir / "synth.log");

  // listen records the live forecasts while replay plays the synthetic stream.
  const auto recorded = dir / "forecasts.rec";
  Process listen({PHASECAST_CLI, "listen", "--forecast-endpoint", d.forecast, "--control-endpoint", d.control,
                  "--quiet", "--idle-exit", "3", "--duration", "120", "--record", recorded.string(),
                  "--summary-json", (dir / "live.json").string()},
                 dir / "listen.log");
  wait_for_subscribers(d, 1);
  ASSERT_EQ(run({PHASECAST_CLI, "replay", "--pose-endpoint", d.pose, "--control-endpoint", d.control, "--stream",
                 "synth", "--speed", "8", rec.string()},
                dir / "replay.log"),
            0)
      << slurp(dir / "replay.log");
  ASSERT_TRUE(listen.wait_for(60s)) << listen.log();
  const auto live = read_json(dir / "live.json");
  ASSERT_TRUE(live.contains("synth")) << listen.log();
  const int frames = live["synth"]["forecasts"];  // 360 less the ~5 % dropped by synth
  EXPECT_GT(frames, 300);
  EXPECT_LT(frames, 360);
  EXPECT_EQ(live["synth"]["missing_seq"].get<int>(), 360 - frames)
      << "the seq skipped are the frames synth dropped";
  const double model = live["synth"]["rmse_deg"], zero = live["synth"]["rmse_zero_velocity_deg"];
  // A stream drawn from the model itself: far better than zero velocity.
  EXPECT_LT(model, 0.1 * zero) << "model " << model << " vs zero velocity " << zero;

  // The recording of forecasts plays back as the same frames: the same errors exactly.
  wait_for_subscribers(d, 0);  // the first listener gone
  Process again({PHASECAST_CLI, "listen", "--forecast-endpoint", d.forecast, "--control-endpoint", d.control,
                 "--stream", "again", "--quiet", "--idle-exit", "3", "--duration", "120",
                 "--summary-json", (dir / "again.json").string()},
                dir / "again.log");
  wait_for_subscribers(d, 1);
  ASSERT_EQ(run({PHASECAST_CLI, "replay", "--pose-endpoint", d.pose, "--control-endpoint", d.control, "--stream",
                 "again", "--max-rate", recorded.string()},
                dir / "replay2.log"),
            0)
      << slurp(dir / "replay2.log");
  ASSERT_TRUE(again.wait_for(60s)) << again.log();
  const auto replayed = read_json(dir / "again.json");
  ASSERT_TRUE(replayed.contains("again")) << again.log();
  EXPECT_EQ(replayed["again"]["forecasts"].get<int>(), frames);
  EXPECT_DOUBLE_EQ(replayed["again"]["rmse_deg"].get<double>(), model);
}

TEST(Tools, ReplayWithoutADaemonFailsClearly) {
  TempDir dir;
  const auto rec = dir / "s.rec";
  ASSERT_EQ(run({PHASECAST_CLI, "synth", "--model", kDefaultModel.string(), "--duration", "1",
                 "--out", rec.string()},
                dir / "synth.log"),
            0);
  const auto nobody = free_endpoints(2);
  EXPECT_EQ(run({PHASECAST_CLI, "replay", "--pose-endpoint", nobody[0], "--control-endpoint", nobody[1], "--wait", "0.5",
                 rec.string()},
                dir / "replay.log"),
            1);
  EXPECT_NE(slurp(dir / "replay.log").find("no phasecastd subscribed"), std::string::npos)
      << slurp(dir / "replay.log");
  std::ofstream(dir / "broken.rec") << "phasecast-recording but not really";
  EXPECT_EQ(run({PHASECAST_CLI, "replay", (dir / "broken.rec").string()}, dir / "broken.log"), 1);
  EXPECT_NE(slurp(dir / "broken.log").find("broken.rec"), std::string::npos)
      << slurp(dir / "broken.log");
}

TEST(Tools, ThePythonExampleClientPrintsTheKneeForecast) {
  TempDir dir;
  DaemonProcess d(dir);
  const auto script =
      std::filesystem::path(PHASECAST_SOURCE_DIR) / "proto" / "examples" / "forecast_client.py";
  Process py({"/usr/bin/python3", script.string(), "--forecast-endpoint", d.forecast, "--control-endpoint", d.control,
              "--count", "5", "py"},
             dir / "py.log");
  auto pub = d.publisher();
  // Keep a stream going until the client has its five forecasts (it joins when it joins).
  for (std::uint64_t i = 0; i < 2000 && py.running(); ++i) {
    client::send_message(pub, "pose/py", proto::encode_pose(model_frame("py", i)));
    std::this_thread::sleep_for(10ms);
  }
  const auto rc = py.wait_for(10s);
  ASSERT_TRUE(rc) << py.log();
  EXPECT_EQ(*rc, 0) << py.log();
  const std::string out = py.log();
  int lines = 0;
  for (auto p = out.find("rtibia.rx now"); p != std::string::npos;
       p = out.find("rtibia.rx now", p + 1))
    ++lines;
  EXPECT_EQ(lines, 5) << out;
  EXPECT_NE(out.find("in 0.50 s"), std::string::npos) << out;
}

// Another capture system, live: a model trained on BVH takes, and the example source
// streaming a take of the same skeleton by channel name, without the toes it does not track.
TEST(Tools, ThePythonBvhSourceStreamsByNameAndTheChannelsItLeavesOutAreUnobserved) {
  PHASECAST_REQUIRE_BANDAI();
  TempDir dir;
  auto take = [](const std::string& which) { return (test::bandai_dir() / ("dataset-1_walk_" + which + ".bvh")).string(); };
  const auto model = dir / "bandai.pcm";
  ASSERT_EQ(run({PHASECAST_CLI, "train", "--styles", "2", "--out", model.string(), take("normal_001"), take("happy_001"),
                 take("old_001"), take("proud_001")},
                dir / "train.log"),
            0)
      << slurp(dir / "train.log");
  DaemonProcess d(dir, {"--model", model.string()});
  const auto python = std::filesystem::path(PHASECAST_SOURCE_DIR) / "python";
  const auto script = python / "examples" / "stream_file.py";
  Process py({"/usr/bin/env", "PYTHONPATH=" + python.string(), "/usr/bin/python3", script.string(), take("active_002"),
              "--stream", "studio", "--pose-endpoint", d.pose,
              "--control-endpoint", d.control, "--leave-out", "Toes_*", "--speed", "3"},
             dir / "py.log");
  const auto rc = py.wait_for(30s);
  ASSERT_TRUE(rc) << py.log();
  ASSERT_EQ(*rc, 0) << py.log();
  EXPECT_NE(py.log().find("sending 54 of the model's 60 channels, not Toes_L.rx Toes_L.ry Toes_L.rz Toes_R.rx"),
            std::string::npos)
      << py.log();
  std::optional<proto::StreamStatus> studio;
  for (int i = 0; i < 50 && !studio; ++i) {  // the last frames may still be on their way
    const auto reply = d.request({"status", std::nullopt, std::nullopt}, 2s);
    ASSERT_TRUE(reply && reply->status);
    for (const auto& st : reply->status->streams)
      if (st.stream == "studio" && st.frames >= 120) studio = st;
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_TRUE(studio) << "the take's 145 frames did not arrive; the source said: " << py.log();
  EXPECT_EQ(studio->dropped, 0u) << studio->error;
  EXPECT_EQ(studio->forecasts, studio->frames);
  const std::vector<std::string> toes{"Toes_L.rz", "Toes_L.rx", "Toes_L.ry", "Toes_R.rz", "Toes_R.rx", "Toes_R.ry"};
  EXPECT_EQ(studio->channels_never_sent, toes) << "in the model's order";
}

TEST(Tools, CtlStatusSaysWhyFramesAreRefusedWhenNoStreamExists) {
  TempDir dir;
  DaemonProcess d(dir);
  auto pub = d.publisher();
  proto::PoseFrame f = model_frame("vicon", 0);
  f.channels = std::vector<std::string>(f.q.size());
  for (std::size_t i = 0; i < f.q.size(); ++i) (*f.channels)[i] = "LeftArm.r" + std::to_string(i);  // not the model's names
  std::string out;
  for (int i = 0; i < 100 && out.find("channel_mismatch") == std::string::npos; ++i) {
    f.seq = static_cast<std::uint64_t>(i);
    client::send_message(pub, "pose/vicon", proto::encode_pose(f));
    std::this_thread::sleep_for(50ms);
    run({PHASECAST_CLI, "ctl", "status", "--control-endpoint", d.control, "--timeout", "2"}, dir / "ctl.log");
    out = slurp(dir / "ctl.log");
  }
  EXPECT_NE(out.find("latest drops"), std::string::npos) << out;
  EXPECT_NE(out.find("vicon"), std::string::npos) << out;
  EXPECT_NE(out.find("channel 'LeftArm.r0' is not one of the model's"), std::string::npos) << out;
  // The same as JSON, with the protocol's keys.
  ASSERT_EQ(run({PHASECAST_CLI, "ctl", "status", "--json", "--control-endpoint", d.control}, dir / "ctl.json"), 0)
      << slurp(dir / "ctl.json");
  const nlohmann::json j = read_json(dir / "ctl.json");
  EXPECT_EQ(j["v"], 1);
  EXPECT_EQ(j["channels"].size(), 56u);
  EXPECT_EQ(j["recent_drops"][0]["reason"], "channel_mismatch") << j.dump(2);
  EXPECT_GE(j["dropped"]["channel_mismatch"].get<int>(), 1);
}

TEST(Tools, EveryToolNamesTheEndpointsAsTheDaemonDoesAndAUsageErrorExits2) {
  TempDir dir;
  DaemonProcess d(dir);
  // PHASECAST_ENDPOINTS moves every tool off the default ports at once.
  EXPECT_EQ(run({"/usr/bin/env", "PHASECAST_ENDPOINTS=control=" + d.control + ",pose=" + d.pose, PHASECAST_CLI, "ctl",
                 "status", "--timeout", "2"},
                dir / "env.log"),
            0)
      << slurp(dir / "env.log");
  EXPECT_NE(slurp(dir / "env.log").find("streams"), std::string::npos) << slurp(dir / "env.log");
  EXPECT_EQ(run({"/usr/bin/env", "PHASECAST_ENDPOINTS=ctrl=" + d.control, PHASECAST_CLI, "ctl", "status"}, dir / "bad-env.log"), 2);
  EXPECT_NE(slurp(dir / "bad-env.log").find("PHASECAST_ENDPOINTS: 'ctrl=" + d.control + "' is not pose=, forecast= or control="),
            std::string::npos)
      << slurp(dir / "bad-env.log");
  // An earlier release's flag says what it is now; any usage error exits 2, for every tool.
  EXPECT_EQ(run({PHASECAST_CLI, "ctl", "status", "--control", d.control}, dir / "renamed.log"), 2);
  EXPECT_NE(slurp(dir / "renamed.log").find("--control: is now --control-endpoint"), std::string::npos)
      << slurp(dir / "renamed.log");
  EXPECT_EQ(run({PHASECAST_CLI, "replay", "--endpoint", d.pose, "x.amc"}, dir / "renamed2.log"), 2);
  EXPECT_NE(slurp(dir / "renamed2.log").find("is now --pose-endpoint"), std::string::npos) << slurp(dir / "renamed2.log");
  EXPECT_EQ(run({PHASECAST_CLI, "listen", "--endpoint", d.forecast}, dir / "renamed3.log"), 2);
  EXPECT_NE(slurp(dir / "renamed3.log").find("is now --forecast-endpoint"), std::string::npos) << slurp(dir / "renamed3.log");
  EXPECT_EQ(run({PHASECAST_CLI, "eval", "--no-such-flag"}, dir / "usage.log"), 2);
  EXPECT_EQ(run({PHASECAST_CLI}, dir / "none.log"), 2) << "no command";
  EXPECT_EQ(run({PHASECASTD, "--no-such-flag"}, dir / "daemon-usage.log"), 2);
  EXPECT_EQ(run({PHASECAST_CLI, "--help"}, dir / "help.log"), 0);
}

TEST(Tools, LoadgenScoresEveryForecastOfPacedStreamsAndMeasuresTheTransportCeiling) {
  TempDir dir;
  DaemonProcess d(dir);
  const auto out = dir / "load.json";
  ASSERT_EQ(run({PHASECAST_CLI, "loadgen", "--model", kDefaultModel.string(), "--pose-endpoint", d.pose,
                 "--forecast-endpoint", d.forecast, "--control-endpoint", d.control, "--streams", "8",
                 "--sources", "2", "--rate", "60", "--warmup", "1", "--duration", "1.5", "--json",
                 out.string()},
                dir / "load.log"),
            0)
      << slurp(dir / "load.log");
  const auto runs = read_json(out);
  ASSERT_EQ(runs.size(), 1u) << runs.dump();
  const auto& r = runs[0];
  EXPECT_EQ(r["target"], "phasecastd");
  EXPECT_NEAR(r["sent"].get<double>(), 8 * 60 * 1.5, 16) << "paced at 60 Hz per stream";
  EXPECT_EQ(r["sent_including_warmup"].get<int>(), 8 * 60 * 2.5);
  EXPECT_EQ(r["received"], r["sent"]) << "a light load loses nothing";
  EXPECT_EQ(r["daemon_dropped"].get<int>(), 0);
  EXPECT_EQ(r["daemon_published"], r["sent_including_warmup"]);
  const double p50 = r["latency_ms"]["p50"], p99 = r["latency_ms"]["p99"];
  EXPECT_GT(p50, 0.0);
  EXPECT_LE(p50, p99);
  EXPECT_LT(p99, 1000.0);

  const auto ceiling = dir / "ceiling.json";
  ASSERT_EQ(run({PHASECAST_CLI, "loadgen", "--model", kDefaultModel.string(), "--ceiling",
                 "--duration", "0.3", "--json", ceiling.string()},
                dir / "ceiling.log"),
            0)
      << slurp(dir / "ceiling.log");
  const auto c = read_json(ceiling);
  ASSERT_EQ(c.size(), 2u) << c.dump();
  EXPECT_EQ(c[0]["kind"], "forecast");
  EXPECT_GT(c[0]["message_bytes"].get<int>(), 16000) << "30 steps x 56 channels, mean and std";
  EXPECT_EQ(c[1]["kind"], "pose");
  EXPECT_LT(c[1]["message_bytes"].get<int>(), 1000);
  for (const auto& k : c) {
    EXPECT_GT(k["messages"].get<double>(), 100) << k.dump();
    EXPECT_GT(k["cpu_us_per_message"].get<double>(), 0.0) << k.dump();
  }
  EXPECT_NE(slurp(dir / "ceiling.log").find("cores of this machine"), std::string::npos);
}

TEST(Tools, LoadgenRampsTheStreamsOfAProfileAndSaysWhatItCarriedAndSustained) {
  TempDir dir;
  DaemonProcess d(dir, {}, "[forecast]\noutputs = [\"root\", \"positions\", \"positions_std\"]\nsteps = 5\n");
  const auto out = dir / "ramp.json";
  ASSERT_EQ(run({PHASECAST_CLI, "loadgen", "--model", kDefaultModel.string(), "--pose-endpoint", d.pose,
                 "--forecast-endpoint", d.forecast, "--control-endpoint", d.control, "--ramp", "2,4", "--rate", "30",
                 "--warmup", "0.5", "--duration", "1", "--max-p99", "2000", "--json", out.string()},
                dir / "ramp.log"),
            0)
      << slurp(dir / "ramp.log");
  const auto runs = read_json(out);
  ASSERT_EQ(runs.size(), 2u) << runs.dump();
  EXPECT_EQ(runs[0]["streams"], 2);
  EXPECT_EQ(runs[1]["streams"], 4);
  for (const auto& r : runs) {
    EXPECT_EQ(r["received"], r["sent"]) << r.dump();
    const auto& p = r["profile"];
    EXPECT_EQ(p["n"], 5);
    EXPECT_EQ(p["d"], 0) << "no angles";
    EXPECT_EQ(p["root"], true) << "the frames carry a root, the profile sends it";
    EXPECT_EQ(p["p"], 38);
    EXPECT_EQ(p["positions_std"], true);
    EXPECT_LT(p["bytes"].get<int>(), 8000);
  }
  const std::string log = slurp(dir / "ramp.log");
  EXPECT_NE(log.find("profile: no angles, root, positions (p = 38) with std; 5 steps 0.100 s apart"), std::string::npos)
      << log;
  // What a step sustains is a measurement of the machine (docs/protocol.md's table); here,
  // with a latency limit no loaded sanitizer build misses, the largest step is named.
  EXPECT_NE(log.find("sustained: 4 streams at 30 Hz"), std::string::npos) << log;
}

// A minute of the soak (the README reports 30): every forecast of the well-behaved streams
// arrives, through source restarts, reloads, bursts of new ids and a slow subscriber.
TEST(Tools, ASoakMinuteLosesNoForecastOfTheWellBehavedStreams) {
  TempDir dir;
  DaemonProcess d(dir);
  const auto out = dir / "soak.json";
  ASSERT_EQ(run({PHASECAST_CLI, "loadgen", "--model", kDefaultModel.string(), "--pose-endpoint", d.pose,
                 "--forecast-endpoint", d.forecast, "--control-endpoint", d.control, "--soak", "1", "--event-every", "9",
                 "--burst", "1000", "--json", out.string()},
                dir / "soak.log", 180s),
            0)
      << slurp(dir / "soak.log");
  const auto r = read_json(out);
  EXPECT_EQ(r["sent"].get<int>(), 10 * 60 * 60) << "10 streams at 60 Hz for a minute";
  EXPECT_EQ(r["received"], r["sent"]);
  EXPECT_EQ(r["lost"].get<int>(), 0);
  EXPECT_EQ(r["bad"].get<int>(), 0);
  for (const char* event : {"restart", "reload", "burst"}) EXPECT_EQ(r["events"][event].get<int>(), 2) << event;
  EXPECT_TRUE(r["failures"].empty()) << r.dump();
  EXPECT_LT(r["lateness_ms"]["max"].get<double>(), 500.0) << "under the sanitizers, on a loaded machine";
  EXPECT_GT(r["slow_subscriber_received"].get<int>(), 300) << "it read all along";
  const proto::DaemonStatus st = d.status();
  EXPECT_EQ(st.restarts, 2u) << "each source restart started its stream afresh";
  EXPECT_LT(r["rss_mb"]["max"].get<double>() - r["rss_mb"]["start"].get<double>(), 512.0);
}

TEST(ToolsData, AReplayedCmuTrialGetsEveryForecastAndTheErrorsOfEval) {
  PHASECAST_REQUIRE_DATA();
  TempDir dir;
  DaemonProcess d(dir);
  const auto amc = cmu_dir() / "08" / "08_09.amc";
  auto sub = d.subscriber({"forecast/cmu"});
  ASSERT_EQ(run({PHASECAST_CLI, "replay", "--pose-endpoint", d.pose, "--control-endpoint", d.control, "--stream",
                 "cmu", "--max-rate", amc.string()},
                dir / "replay.log"),
            0)
      << slurp(dir / "replay.log");
  const auto got = DaemonProcess::collect(sub, 1000, 5s);
  std::vector<proto::ForecastMessage> fc;
  for (const auto& m : got)
    fc.push_back(std::get<proto::ForecastMessage>(proto::decode_forecast(m.topic, m.payload)));
  const std::size_t T = fc.size();
  ASSERT_EQ(T, 147u) << "08_09: 293 frames at 120 Hz are 147 at 60 Hz, each with a forecast";
  for (std::size_t i = 0; i < T; ++i) ASSERT_EQ(fc[i].seq, i);

  // The 0.5 s error over eval's scored frames (0.2 s in, to the last whole horizon).
  const int N = fc[0].n, D = fc[0].d;
  double sse = 0.0, count = 0.0;
  for (std::size_t i = 12; i + N < T; ++i)
    for (int c = 0; c < D; ++c) {
      const double e = fc[i].mean[(N - 1) * D + c] - fc[i + N].observed[c];
      sse += e * e, count += 1;
    }
  const double wire = std::sqrt(sse / count);
  ASSERT_EQ(run({PHASECAST_CLI, "eval", "--model", kDefaultModel.string(), "--json",
                 (dir / "eval.json").string(), amc.string()},
                dir / "eval.log"),
            0)
      << slurp(dir / "eval.log");
  const double offline = read_json(dir / "eval.json")["segments"][0]["rmse_deg"]["0.5"];
  EXPECT_NEAR(wire, offline, 1e-3) << "over the wire " << wire << " vs phasecast eval " << offline;
}

TEST(ToolsData, APlannerScoringTheReplayedPositionsOverTheWireGetsEvalsFigure) {
  PHASECAST_REQUIRE_DATA();
  TempDir dir;
  // Subject 02 is the shipped model's skeleton: the daemon places the forecast on it, and
  // eval on the person's own.
  DaemonProcess d(dir, {}, "[forecast]\noutputs = [\"angles\", \"root\", \"positions\", \"positions_std\"]\n");
  const auto amc = cmu_dir() / "02" / "02_01.amc";
  auto sub = d.subscriber({"forecast/cmu"});
  // Paced at the capture's rate: as fast as it goes, a build under the sanitizers (milliseconds
  // a frame for the 3D forecast) would be overloaded and rightly shed frames.
  ASSERT_EQ(run({PHASECAST_CLI, "replay", "--pose-endpoint", d.pose, "--control-endpoint", d.control, "--stream", "cmu", amc.string()},
                dir / "replay.log"),
            0)
      << slurp(dir / "replay.log");
  const Model model = load_model(kDefaultModel);
  const AsfSkeleton asf = parse_asf(cmu_dir() / "02" / "02.asf");
  MotionClip clip = parse_amc(amc, asf);
  clip.skeleton = std::make_shared<const Skeleton>(skeleton_from_asf(asf));
  const Segment truth = segment_of(clip, model);
  const auto T = static_cast<std::size_t>(truth.frames.rows());
  std::vector<proto::ForecastMessage> fc;
  for (const auto& m : DaemonProcess::collect(sub, T, 20s))
    fc.push_back(std::get<proto::ForecastMessage>(proto::decode_forecast(m.topic, m.payload)));
  ASSERT_EQ(fc.size(), T) << "every frame's forecast";
  ASSERT_GT(fc[0].p, 0);
  // The planner's score: each forecast's last step against the true joints then, placed by
  // the library's kinematics at the recorded root (eval's truth).
  BodyForecaster body(model, clip.skeleton);
  const int N = fc[0].n, P = fc[0].p;
  Eigen::Matrix3Xd placed;
  double sum_m = 0.0, count = 0.0;
  for (std::size_t i = 12; i + N < T; ++i) {
    body.place(truth.frames.row(static_cast<Eigen::Index>(i + N)).transpose(),
               root_pose_row(truth.root_poses, static_cast<Eigen::Index>(i + N)), placed);
    double joints_m = 0.0;
    for (const int j : body.distinct_joints())  // eval's points, each counted once
      joints_m += (Eigen::Vector3f(&fc[i].position[3 * ((N - 1) * P + j)]).cast<double>() - placed.col(j)).norm();
    sum_m += joints_m / static_cast<double>(body.distinct_joints().size()), count += 1;
  }
  const double wire_mm = 1e3 * sum_m / count;
  ASSERT_EQ(run({PHASECAST_CLI, "eval", "--model", kDefaultModel.string(), "--json", (dir / "eval.json").string(),
                 amc.string()},
                dir / "eval.log"),
            0)
      << slurp(dir / "eval.log");
  const double eval_mm = read_json(dir / "eval.json")["segments"][0]["body"]["model"]["global_mpjpe_mm"]["0.5"];
  std::printf("global MPJPE at 0.5 s: over the wire %.4f mm, phasecast eval %.4f mm\n", wire_mm, eval_mm);
  EXPECT_NEAR(wire_mm, eval_mm, 0.1);
}

TEST(ToolsData, EvalDrawsTheRootsPathFromAboveAndTheForecastGhostsOfTheBody) {
  PHASECAST_REQUIRE_DATA();
  TempDir dir;
  const auto amc = cmu_dir() / "02" / "02_01.amc";
  ASSERT_EQ(run({PHASECAST_CLI, "eval", "--model", kDefaultModel.string(), "--json", (dir / "eval.json").string(),
                 "--plot", (dir / "e.png").string(), "--ghost-at", "1,2", amc.string()},
                dir / "eval.log"),
            0)
      << slurp(dir / "eval.log");
  for (const char* png : {"e-root.png", "e-ghost.png"}) {
    const std::string bytes = slurp(dir / png);
    EXPECT_EQ(bytes.substr(0, 8), "\x89PNG\r\n\x1a\n") << png;
    EXPECT_GT(bytes.size(), 20000u) << png << " draws next to nothing";
  }
  // The root CSV is eval's root error: the mean miss over its rows is the JSON's at 0.5 s.
  const nlohmann::json j = read_json(dir / "eval.json");
  std::ifstream root_csv(dir / "e-root.csv");
  std::string line;
  std::getline(root_csv, line);
  ASSERT_EQ(line, "segment,up_axis,t_s,true_x_m,true_y_m,true_z_m,predicted_x_m,predicted_y_m,predicted_z_m");
  double sum_m = 0.0;
  int rows = 0;
  while (std::getline(root_csv, line)) {
    std::vector<double> v;
    std::stringstream cells(line.substr(line.find(',') + 1));
    for (std::string cell; std::getline(cells, cell, ',');) v.push_back(std::stod(cell));
    ASSERT_EQ(v.size(), 8u) << line;
    sum_m += std::sqrt(std::pow(v[2] - v[5], 2) + std::pow(v[3] - v[6], 2) + std::pow(v[4] - v[7], 2));
    ++rows;
  }
  EXPECT_EQ(rows, j["segments"][0]["scored_frames"].get<int>());
  EXPECT_NEAR(1e3 * sum_m / rows, j["segments"][0]["body"]["model"]["root_error_mm"]["0.5"].get<double>(), 0.01);
  // Two instants, each: now, then the truth and the forecast at 0.1 s steps to 0.5 s.
  std::ifstream ghost_csv(dir / "e-ghost.csv");
  std::getline(ghost_csv, line);
  int ghost_rows = 0, with_std = 0;
  while (std::getline(ghost_csv, line)) {
    ++ghost_rows;
    with_std += line.back() != ',' ? 1 : 0;
  }
  const int P = static_cast<int>(j["segments"][0]["body"]["joints"].size());
  EXPECT_EQ(ghost_rows, 2 * P * (1 + 2 * 5));
  EXPECT_EQ(with_std, 2 * P) << "the std at the horizon only";
}

}  // namespace
}  // namespace phasecast::test
