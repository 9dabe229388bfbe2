// phasecastd: serves 0.5 s forecasts of human periodic motion over ZeroMQ.
#include <signal.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <iostream>

#include "config.h"
#include "phasecast/error.h"
#include "phasecast/training.h"
#include "server.h"

namespace {

/// Block the signals the server takes through a signalfd, in this thread and (by
/// inheritance) every thread started later, ZeroMQ's included.
int block_signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  if (pthread_sigmask(SIG_BLOCK, &set, nullptr) != 0)
    throw phasecast::Error("cannot block signals");
  const int fd = signalfd(-1, &set, SFD_CLOEXEC);
  if (fd < 0) throw phasecast::Error("cannot create a signalfd");
  return fd;
}

}  // namespace

int main(int argc, char** argv) {
  using phasecast::daemon::DaemonConfig;
  spdlog::set_default_logger(spdlog::stderr_color_mt("phasecastd"));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");

  CLI::App app{
      "phasecastd: forecasts human periodic motion (walking, running) 0.5 s ahead for many "
      "streams.\n"
      "Subscribes to pose frames (topic pose/<stream>), publishes one forecast per accepted frame\n"
      "(forecast/<stream>) and a status message once a second (status); control over REQ/REP\n"
      "(status, reset, reload). Wire contract: proto/README.md. With no arguments it serves the\n"
      "shipped default model on the default loopback endpoints. Settings come from the built-in\n"
      "defaults, then --config FILE (TOML, see config/phasecastd.toml), then these flags.\n"
      "Signals: SIGHUP reloads the model file, SIGINT/SIGTERM flush and exit 0."};
  app.set_version_flag("--version", std::string("phasecastd ") + phasecast::version());
  app.get_formatter()->column_width(34);

  DaemonConfig defaults;
  std::string config_file, model, pose, forecast, control, preset, log_level;
  std::optional<double> horizon, lambda, gate, gap, idle;
  std::optional<int> threads, max_streams;
  std::optional<std::size_t> max_payload;
  bool print_config = false;
  app.add_option("-c,--config", config_file,
                 "TOML configuration file (config/phasecastd.toml documents every key)")
      ->check(CLI::ExistingFile);
  app.add_option("-m,--model", model,
                 "model file to serve [model.path; default: the shipped config/default.pcm]");
  app.add_option("--pose-endpoint", pose,
                 "SUB endpoint for pose frames [endpoints.pose = " + defaults.pose_endpoint + "]");
  app.add_option("--forecast-endpoint", forecast,
                 "PUB endpoint for forecasts and status [endpoints.forecast = " +
                     defaults.forecast_endpoint + "]");
  app.add_option(
      "--control-endpoint", control,
      "REP endpoint for control [endpoints.control = " + defaults.control_endpoint + "]");
  app.add_option("--preset", preset, "estimator preset: default or paper [model.preset]");
  app.add_option("--horizon", horizon, "forecast horizon, seconds [forecast.horizon_s = 0.5]");
  app.add_option("--lambda", lambda,
                 "forgetting factor of the on-line EM, (0, 1] [estimator.forgetting = 0.99]");
  app.add_option("--gate", gate,
                 "frame gate, median |normalised residual| [estimator.gate_level = 8]");
  app.add_option("--max-gap", gap,
                 "gap between frames that re-initialises a stream, s [estimator.max_gap_s = 0.5]");
  app.add_option(
      "--idle-timeout", idle,
      "drop a stream after this many seconds without frames [streams.idle_timeout_s = 30]");
  app.add_option("--max-streams", max_streams,
                 "refuse new streams beyond this [streams.max_streams = 10000]");
  app.add_option("--max-payload", max_payload,
                 "largest pose payload accepted, bytes [streams.max_payload_bytes = 1048576]");
  app.add_option("-j,--threads", threads,
                 "worker threads, 0 = the number of cores [runtime.threads = 0]");
  app.add_option("--log-level", log_level,
                 "trace, debug, info, warn, error, critical or off [runtime.log_level = info]");
  app.add_flag("--print-config", print_config,
               "print the effective configuration as TOML and exit");

  try {
    app.parse(argc, argv);
    DaemonConfig config;
    if (!config_file.empty()) phasecast::daemon::load_config_file(config_file, config);
    if (!model.empty()) config.model_path = model;
    if (!pose.empty()) config.pose_endpoint = pose;
    if (!forecast.empty()) config.forecast_endpoint = forecast;
    if (!control.empty()) config.control_endpoint = control;
    if (!preset.empty()) config.preset = preset;
    if (!log_level.empty()) config.log_level = log_level;
    if (horizon) config.horizon_s = *horizon;
    if (lambda) config.forgetting = *lambda;
    if (gate) config.gate_level = *gate;
    if (gap) config.max_gap_s = *gap;
    if (idle) config.idle_timeout_s = *idle;
    if (max_streams) config.max_streams = *max_streams;
    if (max_payload) config.max_payload_bytes = *max_payload;
    if (threads) config.threads = *threads;
    if (config.model_path.empty()) config.model_path = phasecast::daemon::default_model_path();
    config.validate();
    if (print_config) {
      std::cout << config.to_toml();
      return 0;
    }
    spdlog::set_level(spdlog::level::from_str(config.log_level));
    spdlog::flush_on(spdlog::level::info);
    const int signal_fd = block_signals();
    phasecast::daemon::Server server(config);
    const int rc = server.run(signal_fd);
    ::close(signal_fd);
    return rc;
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const phasecast::Error& e) {
    spdlog::critical("{}", e.what());
    return 1;
  } catch (const std::exception& e) {
    spdlog::critical("unexpected error: {}", e.what());
    return 2;
  }
}
