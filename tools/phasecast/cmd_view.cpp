// phasecast view: a live 3D view in the browser of every stream, its forecast ghost and
// its uncertainty. The daemon's forecasts and status come in on a ZeroMQ subscriber; one
// web page, three.js (Debian's libjs-three, served from here: no CDN) and a WebSocket that
// carries each stream's latest state go out (web_server.h).
//
//   forecast SUB ──> reader thread: ViewState (under a lock)
//   browsers <── server thread: HTTP files, WebSocket, a 60 Hz tick sending each browser the
//                latest state when it has taken the last (LatestOnly), else counting a drop
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>

#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <nlohmann/json.hpp>
#include <thread>

#include "commands.h"
#include "phasecast/body_forecast.h"
#include "phasecast/error.h"
#include "phasecast/model.h"
#include "phasecast/shipped_files.h"
#include "view_state.h"
#include "web_server.h"
#include "wire.h"

namespace phasecast::cli {

namespace {

using Clock = std::chrono::steady_clock;

struct ViewArgs {
  std::string http = "127.0.0.1:8080";
  std::string forecast, control;  // add_endpoint_options
  KeyFiles keys;
  std::optional<std::filesystem::path> model;
  std::filesystem::path three_dir = "/usr/share/javascript/three";
  double tick_hz = 60.0;
  double duration_s = 0.0;
};

/// The page's own files: <prefix>/share/phasecast/view, or the sources' tools/view.
std::filesystem::path page_dir() {
  return shipped_file("index.html", {"../share/phasecast/view"}, PHASECAST_BUILD_DIR, PHASECAST_SOURCE_VIEW_DIR "/index.html",
                      "reinstall phasecast")
      .parent_path();
}

/// The served skeleton's bones, from --model or the model the daemon says it serves.
ViewSkeleton skeleton_of(const ViewArgs& a, zmq::context_t& ctx, const client::Keys& keys) {
  std::filesystem::path path;
  if (a.model) {
    path = *a.model;
  } else {
    const auto reply = client::control_request(ctx, a.control, {"status", std::nullopt, std::nullopt},
                                               std::chrono::milliseconds(3000), keys);
    if (!reply || !reply->status)
      throw Error(fmt::format("no phasecastd answers on {} (start it, or give --model for the bones)", a.control));
    path = reply->status->model;
  }
  const Model model = load_model(path);
  if (const std::string why = BodyForecaster::unavailable_because(model); !why.empty())
    throw Error(fmt::format("{}: no bones to draw: {}", path.string(), why));
  const BodyForecaster body(model);
  spdlog::info("view: bones of {} ({} joints)", path.string(), body.joints());
  return {body.joint_names(), body.joint_parents(), static_cast<int>(model.root_motion->frame.up)};
}

/// ADDRESS and PORT of --http; a usage error naming the flag otherwise.
std::pair<std::string, int> http_address(const std::string& http) {
  const auto colon = http.rfind(':');
  int port = 0;
  if (colon != std::string::npos && colon > 0) port = std::atoi(http.c_str() + colon + 1);
  if (port < 1 || port > 65535)
    throw CLI::ValidationError("--http", fmt::format("'{}' is not ADDRESS:PORT (e.g. 127.0.0.1:8080)", http));
  std::string address = http.substr(0, colon);
  if (address.size() > 2 && address.front() == '[' && address.back() == ']') address = address.substr(1, address.size() - 2);
  return {address, port};
}

struct Browser {
  LatestOnly sending;
  std::string address;
  nlohmann::json reported;  // the page's own counters (received, drawn, frame rate)
};

/// The daemon's forecasts in, the browsers' states out (the file's comment has the threads).
class Bridge {
 public:
  Bridge(const ViewArgs& a, ViewSkeleton skeleton)
      : args_(a),
        state_(std::move(skeleton)),
        page_dir_(page_dir()),
        web_({[this](const std::string& path) { return serve(path); },
              [this](WebServer::Client c, const std::string& address) { open(c, address); },
              [this](WebServer::Client c) { close(c); },
              [this](WebServer::Client c, const std::string& text) { report(c, text); }}) {}

  /// Serve until SIGINT/SIGTERM or --duration, reading forecasts from `sub`.
  void run(zmq::socket_t& sub) {
    const auto [address, port] = http_address(args_.http);
    try {
      web_.listen(address, port);
    } catch (const std::exception& e) {
      throw Error(fmt::format("--http {}: {}", args_.http, e.what()));
    }
    spdlog::info("view: http://{}/ (forecasts from {}; Ctrl-C stops)", args_.http, args_.forecast);
    started_ = last_log_ = Clock::now();
    ticks_.emplace(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / args_.tick_hz)), started_);
    std::thread reader([&] { read(sub); });
    web_.after(ticks_->wait_ms(Clock::now()), [this] { on_tick(); });
    web_.run();
    reading_ = false;
    reader.join();
    for (const auto& [c, b] : browsers_)
      spdlog::info("view: the browser at {}: {} states sent, {} dropped", b.address, b.sending.sent(), b.sending.dropped());
  }

 private:
  /// Wakes at most every kBatch and then reads everything that arrived meanwhile: a wake
  /// per forecast (600 a second at 10 streams) spent a third of the bridge's CPU in system
  /// calls (10 ms rather than 5 took the bridge from 5 to 4.2 % of a core, docs/decisions.md).
  /// A state is then up to kBatch older, against a browser's 16.7 ms frame.
  static constexpr std::chrono::milliseconds kBatch{10};
  void read(zmq::socket_t& sub) {
    while (reading_) {
      if (!client::wait_readable(sub, std::chrono::milliseconds(100))) continue;
      for (auto parts = client::receive_multipart(sub); reading_ && !parts.empty(); parts = client::receive_multipart(sub))
        take(parts);
      std::this_thread::sleep_for(kBatch);
    }
  }

  /// One message from the daemon: a status or a forecast into the state (a bad one logged).
  void take(const std::vector<zmq::message_t>& parts) {
    if (parts.size() != 2) return;
    const std::string_view topic = parts[0].to_string_view();
    const std::span<const std::uint8_t> payload(static_cast<const std::uint8_t*>(parts[1].data()), parts[1].size());
    if (topic == proto::kStatusTopic) {
      if (auto s = proto::decode_status(payload); auto* status = std::get_if<proto::DaemonStatus>(&s)) {
        const std::lock_guard lock(mutex_);
        state_.on_status(*status);
      }
      return;
    }
    auto decoded = proto::decode_forecast(topic, payload);
    if (auto* rej = std::get_if<proto::Rejection>(&decoded)) {
      spdlog::warn("view: ignoring a bad forecast on '{}': {}", topic.substr(0, 80), rej->detail);
      return;
    }
    const double wall_s = std::chrono::duration<double>(Clock::now() - started_).count();
    const std::lock_guard lock(mutex_);
    state_.on_forecast(std::move(std::get<proto::ForecastMessage>(decoded)), wall_s);
  }

  /// Every tick: each browser gets the latest state if it has taken the last one.
  void on_tick() {
    if (g_stop || (args_.duration_s > 0 && Clock::now() - started_ > std::chrono::duration<double>(args_.duration_s)))
      return web_.stop();
    std::uint64_t version = 0;
    {
      const std::lock_guard lock(mutex_);
      version = state_.version();
      if (version != built_version_ && !browsers_.empty()) {
        const auto now = std::chrono::system_clock::now().time_since_epoch();
        built_ = state_.state_message(std::chrono::duration_cast<std::chrono::milliseconds>(now).count());
        built_version_ = version;
      }
    }
    for (auto& [c, b] : browsers_)
      if (built_version_ == version && b.sending.ready(version, web_.unsent_bytes(c)))
        web_.send(c, built_, WebServer::Frame::kBinary);  // web_server.h says why binary
    if (Clock::now() - last_log_ >= std::chrono::seconds(10)) log_load();
    const auto now = Clock::now();
    ticks_->next(now);
    web_.after(ticks_->wait_ms(now), [this] { on_tick(); });
  }

  WebServer::Reply serve(const std::string& path) {
    static const std::map<std::string, std::pair<bool, std::string>> files = {  // path -> (ours, file)
        {"/", {true, "index.html"}},
        {"/view.js", {true, "view.js"}},
        {"/three.min.js", {false, "build/three.min.js"}},
        {"/OrbitControls.js", {false, "examples/js/controls/OrbitControls.js"}}};
    if (path == "/stats") return {200, "application/json", stats().dump()};
    const auto it = files.find(path);
    if (it == files.end()) return {404, "text/plain", "not found: " + path + "\n"};
    const auto file = (it->second.first ? page_dir_ : args_.three_dir) / it->second.second;
    std::ifstream in(file, std::ios::binary);
    if (!in) return {500, "text/plain", file.string() + ": cannot be read (is libjs-three installed?)\n"};
    std::string body((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    return {200, path.ends_with(".js") ? "text/javascript" : "text/html; charset=utf-8", std::move(body)};
  }

  void open(WebServer::Client c, const std::string& address) {
    browsers_[c].address = address;
    std::string skeleton;
    {
      const std::lock_guard lock(mutex_);
      skeleton = state_.skeleton_message();
    }
    web_.send(c, skeleton);
    spdlog::info("view: a browser connected from {} ({} now)", address, browsers_.size());
  }
  void close(WebServer::Client c) {
    const auto it = browsers_.find(c);
    if (it == browsers_.end()) return;
    spdlog::info("view: the browser at {} left: {} states sent, {} dropped while it was behind", it->second.address,
                 it->second.sending.sent(), it->second.sending.dropped());
    browsers_.erase(it);
  }
  void report(WebServer::Client c, const std::string& text) {
    const auto it = browsers_.find(c);
    if (it == browsers_.end()) return;
    auto j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_object() && j.size() <= 16) it->second.reported = std::move(j);  // what the page says it drew
  }

  nlohmann::json stats() {
    nlohmann::json out = {{"browsers", nlohmann::json::array()}};
    {
      const std::lock_guard lock(mutex_);
      out["streams"] = state_.streams();
      out["version"] = state_.version();
    }
    for (const auto& [c, b] : browsers_)
      out["browsers"].push_back({{"address", b.address}, {"sent", b.sending.sent()},
                                 {"dropped", b.sending.dropped()}, {"page", b.reported}});
    return out;
  }

  /// The bridge's own CPU since the last line, in all and per stream.
  void log_load() {
    rusage use{};
    ::getrusage(RUSAGE_SELF, &use);
    const double cpu_s = static_cast<double>(use.ru_utime.tv_sec + use.ru_stime.tv_sec) +
                         1e-6 * static_cast<double>(use.ru_utime.tv_usec + use.ru_stime.tv_usec);
    const double share = (cpu_s - last_cpu_s_) / std::chrono::duration<double>(Clock::now() - last_log_).count();
    std::size_t streams = 0;
    {
      const std::lock_guard lock(mutex_);
      streams = state_.streams();
    }
    spdlog::info("view: {} stream(s), {} browser(s), {:.1f} % of a core ({:.2f} % a stream)", streams, browsers_.size(),
                 100.0 * share, streams ? 100.0 * share / static_cast<double>(streams) : 0.0);
    last_cpu_s_ = cpu_s;
    last_log_ = Clock::now();
  }

  const ViewArgs& args_;
  std::mutex mutex_;  // state_: the reader writes it, the ticks read it
  ViewState state_;
  std::filesystem::path page_dir_;
  WebServer web_;
  std::map<WebServer::Client, Browser> browsers_;  // the server's thread only
  Clock::time_point started_{}, last_log_{};
  std::optional<TickSchedule> ticks_;  // from run()
  double last_cpu_s_ = 0.0;
  std::string built_;  // the state message of built_version_, made once for every browser
  std::uint64_t built_version_ = 0;
  std::atomic<bool> reading_{true};
};

void run_view(const ViewArgs& a) {
  install_stop_handler();
  zmq::context_t ctx(1);
  const client::Keys keys = client::Keys::from_files(a.keys.server, a.keys.own);
  ViewSkeleton skeleton = skeleton_of(a, ctx, keys);
  zmq::socket_t sub = client::connect_subscriber(ctx, a.forecast, {"forecast/", std::string(proto::kStatusTopic)}, keys);
  Bridge bridge(a, std::move(skeleton));
  bridge.run(sub);
}

}  // namespace

void add_view(CLI::App& app) {
  auto a = std::make_shared<ViewArgs>();
  CLI::App* cmd = app.add_subcommand(
      "view", "Serve a live 3D view of every stream, its forecast ghost and uncertainty, to a browser.");
  cmd->footer(
      "Open http://ADDRESS:PORT/ in a browser: every stream's skeleton on a floor grid in the\n"
      "capture's world frame, its forecast ghosts up to the horizon with +-2 std spheres, the\n"
      "root's predicted path, and per stream its status, cycle period, speed, the error of the\n"
      "forecast just come due beside zero velocity, its style and the last 10 s of error.\n"
      "Needs a daemon publishing positions ([forecast] outputs = [\"angles\", \"root\",\n"
      "\"positions\", \"positions_std\"]). A browser that falls behind gets the latest state,\n"
      "never a queue; /stats shows what each was sent and dropped.\n"
      "Example: phasecast view --http 127.0.0.1:8080");
  cmd->add_option("--http", a->http, "ADDRESS:PORT the page is served on (loopback by default)")->capture_default_str();
  add_endpoint_options(cmd, nullptr, &a->forecast, &a->control, ", for the model the bones come from");
  add_key_options(cmd, a->keys);
  cmd->add_option("--model", a->model, "the bones from this model file (default: the one the daemon serves)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--three-dir", a->three_dir, "where three.js is (Debian's libjs-three)")->capture_default_str();
  cmd->add_option("--tick", a->tick_hz, "states sent to each browser per second, at most")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 240.0));
  cmd->add_option("--duration", a->duration_s, "stop after this many seconds (0: at Ctrl-C)");
  cmd->callback([a] { run_view(*a); });
}

}  // namespace phasecast::cli
