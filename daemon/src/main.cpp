// phasecastd: serves 0.5 s forecasts of human periodic motion over ZeroMQ.
#include <fmt/format.h>
#include <signal.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <functional>
#include <iostream>
#include <memory>
#include <optional>
#include <vector>

#include "config.h"
#include "phasecast/error.h"
#include "phasecast/estimator/settings.h"
#include "phasecast/version.h"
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

using phasecast::daemon::DaemonConfig;

/// The command line: flags over a config file over the built-in defaults.
struct CommandLine {
  CLI::App app{
      "phasecastd: forecasts human periodic motion (walking, running) 0.5 s ahead for many streams.\n"
      "Subscribes to pose frames (topic pose/<stream>), publishes one forecast per accepted frame\n"
      "(forecast/<stream>) and a status message once a second (status); control requests from REQ\n"
      "clients (status, reset, reload). Wire contract: docs/protocol.md. With no arguments it serves the\n"
      "shipped default model on the default loopback endpoints. Settings come from the built-in\n"
      "defaults, then --config FILE (TOML, see config/phasecastd.toml), then these flags.\n"
      "Signals: SIGHUP reloads the model file, SIGINT/SIGTERM flush and exit 0."};
  std::vector<std::function<void(DaemonConfig&)>> overrides;  // one per flag given
  std::string config_file, model, models_dir, server_key;
  std::vector<std::string> clients, control_clients, outputs;
  bool print_config = false;

  CommandLine();
  /// The defaults, then --config, then the flags; validated.
  DaemonConfig config() const;

 private:
  // Each flag overrides one config field; its help names the file key and shows the
  // built-in default, read from DaemonConfig itself so the two cannot drift apart.
  template <typename T>
  void flag(const char* name, T DaemonConfig::*field, const std::string& help, const char* key) {
    static const DaemonConfig defaults;
    auto value = std::make_shared<std::optional<T>>();
    app.add_option(name, *value, fmt::format("{} [{} = {}]", help, key, defaults.*field));
    overrides.push_back([value, field](DaemonConfig& c) {
      if (*value) c.*field = **value;
    });
  }
  // An estimator override: unset means the preset's value, shown for both presets.
  void estimator_flag(const char* name, const char* setting, const std::string& help) {
    auto value = std::make_shared<std::optional<double>>();
    using phasecast::EstimatorConfig;
    using phasecast::Preset;
    const phasecast::EstimatorSetting& s = *phasecast::find_estimator_setting(setting);
    app.add_option(name, *value,
                   fmt::format("{} [estimator.{}; default preset {}, paper {}]", help, setting,
                               s.value_text(EstimatorConfig::preset(Preset::kProduct)),
                               s.value_text(EstimatorConfig::preset(Preset::kPaper))));
    overrides.push_back([value, setting](DaemonConfig& c) {
      if (*value) c.estimator_overrides[setting] = **value;
    });
  }
};

CommandLine::CommandLine() {
  app.set_version_flag("--version", std::string("phasecastd ") + phasecast::version());
  app.get_formatter()->column_width(34);
  app.add_option("-c,--config", config_file, "TOML configuration file (config/phasecastd.toml documents every key)")
      ->check(CLI::ExistingFile);
  app.add_option("-m,--model", model, "model file to serve; SIGHUP reloads it [model.path; default: the shipped config/default.pcm]");
  app.add_option("--models-dir", models_dir,
                 "the directory a reload request may name a model file in, by name [model.dir; unset: a request "
                 "reloads --model only]");
  flag("--pose-endpoint", &DaemonConfig::pose_endpoint, "SUB endpoint for pose frames", "endpoints.pose");
  flag("--forecast-endpoint", &DaemonConfig::forecast_endpoint, "PUB endpoint for forecasts and status",
       "endpoints.forecast");
  flag("--control-endpoint", &DaemonConfig::control_endpoint, "ROUTER endpoint for control (REQ clients)", "endpoints.control");
  flag("--preset", &DaemonConfig::preset, "estimator preset: default or paper", "model.preset");
  flag("--horizon", &DaemonConfig::horizon_s, "forecast horizon, seconds", "forecast.horizon_s");
  app.add_option("--outputs", outputs,
                 fmt::format("what a forecast carries, comma-separated: angles, root, positions, positions_std "
                             "[forecast.outputs = {}]",
                             fmt::join(DaemonConfig{}.outputs, ",")))
      ->delimiter(',');
  flag("--steps", &DaemonConfig::steps, "steps published over the horizon, 0 = every frame", "forecast.steps");
  estimator_flag("--lambda", "forgetting", "forgetting factor of the on-line EM, (0, 1]");
  estimator_flag("--gate", "gate_level", "frame gate, median |normalised residual|");
  estimator_flag("--max-gap", "max_gap_s", "gap between frames that re-initialises a stream, s");
  flag("--idle-timeout", &DaemonConfig::idle_timeout_s, "drop a stream after this many seconds without frames",
       "streams.idle_timeout_s");
  flag("--max-streams", &DaemonConfig::max_streams, "refuse new streams beyond this", "streams.max_streams");
  flag("--max-payload", &DaemonConfig::max_payload_bytes, "largest pose payload accepted, bytes",
       "streams.max_payload_bytes");
  flag("--max-connections", &DaemonConfig::max_connections,
       "connections at a time to each socket; more are refused at their handshake", "zmq.max_connections");
  app.add_option("--server-key", server_key,
                 "the daemon's secret CURVE certificate ('phasecast keygen'): CURVE on every socket "
                 "[security.server_key; default: none, plain text]")
      ->group("Security");
  app.add_option("--clients", clients,
                 "certificates (or directories of *.key) of the clients let in on pose and forecast "
                 "[security.clients]")
      ->group("Security");
  app.add_option("--control-clients", control_clients,
                 "certificates (or directories) let in on control too [security.control_clients]")
      ->group("Security");
  flag("-j,--threads", &DaemonConfig::threads, "worker threads, 0 = the number of cores", "runtime.threads");
  flag("--log-level", &DaemonConfig::log_level, "trace, debug, info, warn, error, critical or off",
       "runtime.log_level");
  app.add_flag("--print-config", print_config, "print the effective configuration as TOML and exit");
}

DaemonConfig CommandLine::config() const {
  DaemonConfig config;
  if (!config_file.empty()) phasecast::daemon::load_config_file(config_file, config);
  if (!model.empty()) config.model_path = model;
  if (!models_dir.empty()) config.models_dir = models_dir;
  if (!server_key.empty()) config.server_key = server_key;
  if (!clients.empty()) config.clients.assign(clients.begin(), clients.end());
  if (!control_clients.empty()) config.control_clients.assign(control_clients.begin(), control_clients.end());
  if (!outputs.empty()) config.outputs = outputs;
  for (const auto& apply : overrides) apply(config);
  if (config.model_path.empty()) config.model_path = phasecast::daemon::default_model_path();
  config.validate();
  return config;
}

/// Raise the soft limit on open files to the hard one. Every connection holds a descriptor,
/// and at the limit ZeroMQ's I/O thread can accept nothing (it spins, and control goes
/// unreachable): the connection limits must fit well within it.
void raise_file_limit(const DaemonConfig& config) {
  constexpr rlim_t kCeiling = 1 << 20;
  rlimit lim{};
  if (::getrlimit(RLIMIT_NOFILE, &lim) != 0) return;
  const rlim_t before = lim.rlim_cur;
  const rlim_t want = lim.rlim_max == RLIM_INFINITY ? kCeiling : std::min(lim.rlim_max, kCeiling);
  if (lim.rlim_cur < want) {
    lim.rlim_cur = want;
    if (::setrlimit(RLIMIT_NOFILE, &lim) != 0) lim.rlim_cur = before;
  }
  // Three public sockets, and room for the model loader, logs and ZeroMQ's own.
  const auto needed = static_cast<rlim_t>(3 * static_cast<std::uint64_t>(config.max_connections) + 256);
  if (lim.rlim_cur < needed)
    spdlog::warn(
        "file descriptors: the limit is {} but 3 sockets x zmq.max_connections {} (+256) need {}: a flood of "
        "connections could exhaust them; raise the hard limit (ulimit -Hn, systemd LimitNOFILE) or lower "
        "zmq.max_connections",
        lim.rlim_cur, config.max_connections, needed);
  else if (lim.rlim_cur != before)
    spdlog::info("file descriptors: limit raised from {} to {}", before, lim.rlim_cur);
}

/// Serve until SIGINT or SIGTERM; the process's exit code.
int serve(const DaemonConfig& config) {
  spdlog::set_level(spdlog::level::from_str(config.log_level));
  spdlog::flush_on(spdlog::level::info);
  raise_file_limit(config);
  const int signal_fd = block_signals();
  phasecast::daemon::Server server(config);
  const int rc = server.run(signal_fd);
  ::close(signal_fd);
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  spdlog::set_default_logger(spdlog::stderr_color_mt("phasecastd"));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");
  CommandLine cli;
  try {
    cli.app.parse(argc, argv);
    const DaemonConfig config = cli.config();
    if (cli.print_config) {
      std::cout << config.to_toml();
      return 0;
    }
    return serve(config);
  } catch (const CLI::ParseError& e) {
    return cli.app.exit(e) == 0 ? 0 : 2;  // --help and --version succeed; any other is a usage error
  } catch (const phasecast::Error& e) {
    spdlog::critical("{}", e.what());
    return 1;
  } catch (const std::exception& e) {
    spdlog::critical("unexpected error: {}", e.what());
    return 1;
  }
}
