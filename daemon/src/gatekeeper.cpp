#include "gatekeeper.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <zmq.h>

#include <algorithm>
#include <cstring>

#include "phasecast/error.h"
#include "phasecast/proto/curve.h"

namespace phasecast::daemon {

namespace {

constexpr const char* kZapEndpoint = "inproc://zeromq.zap.01";  // fixed by RFC 27
constexpr const char* kStopEndpoint = "inproc://phasecast-gatekeeper-stop";
constexpr int kMonitoredEvents = ZMQ_EVENT_ACCEPTED | ZMQ_EVENT_DISCONNECTED | ZMQ_EVENT_HANDSHAKE_SUCCEEDED |
                                 ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL | ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL |
                                 ZMQ_EVENT_HANDSHAKE_FAILED_AUTH;
constexpr auto kAdmissionHolds = std::chrono::seconds(1);  // an admission takes room this long before its success
constexpr int kMaxBacklog = 4096;  // Linux's default net.core.somaxconn
constexpr auto kLogEvery = std::chrono::seconds(1);  // refusals are logged at most this often per door

std::string raw_key(const std::string& z85) {
  std::string raw(32, '\0');
  zmq_z85_decode(reinterpret_cast<std::uint8_t*>(raw.data()), z85.c_str());
  return raw;
}

std::string z85_of(const std::string& raw) {
  if (raw.size() != 32) return "(none)";
  std::array<char, proto::kCurveKeyChars + 1> text{};
  zmq_z85_encode(text.data(), reinterpret_cast<const std::uint8_t*>(raw.data()), raw.size());
  return text.data();
}

std::set<std::string> raw_keys(const std::vector<std::filesystem::path>& sources) {
  std::set<std::string> keys;
  if (sources.empty()) return keys;
  for (const std::string& z85 : proto::read_public_keys(sources)) keys.insert(raw_key(z85));
  return keys;
}

}  // namespace

struct Gatekeeper::Monitor {
  Door door;
  zmq::socket_t pair;  // PAIR connected to the guarded socket's monitor
};

const char* Gatekeeper::door_name(Door d) {
  static constexpr const char* kNames[kDoors] = {"pose", "forecast", "control"};
  return kNames[d];
}

Gatekeeper::Gatekeeper(zmq::context_t& context, const DaemonConfig& config)
    : config_(config),
      context_(context),
      zap_(context, zmq::socket_type::rep),
      stop_tx_(context, zmq::socket_type::pair),
      stop_rx_(context, zmq::socket_type::pair) {
  if (!config.server_key.empty()) {
    if (!proto::curve_available())
      throw Error("security.server_key is set, but this ZeroMQ was built without CURVE (libsodium)");
    server_secret_z85_ = proto::read_certificate(config.server_key, true).secret_key;
  }
  keys_ = read_keys();
  zap_.set(zmq::sockopt::linger, 0);
  zap_.bind(kZapEndpoint);
  stop_rx_.bind(kStopEndpoint);
  stop_tx_.connect(kStopEndpoint);
  if (curve())
    spdlog::info("CURVE on every socket: {} client keys (pose, forecast), {} control keys", keys_->data.size(),
                 keys_->control.size());
  else
    spdlog::info("no CURVE (security.server_key unset): plain text, for loopback or a trusted network");
}

Gatekeeper::~Gatekeeper() {
  if (thread_.joinable()) {
    stop_tx_.send(zmq::str_buffer("stop"), zmq::send_flags::none);
    thread_.join();
  }
}

void Gatekeeper::guard(zmq::socket_t& socket, Door door) {
  socket.set(zmq::sockopt::zap_domain, door_name(door));
  socket.set(zmq::sockopt::handshake_ivl, config_.handshake_timeout_ms);
  // A burst of connections waits in the kernel's queue, not in SYN retries seconds apart
  // (ZeroMQ's default is 100; the kernel caps it at net.core.somaxconn).
  socket.set(zmq::sockopt::backlog, std::min(config_.max_connections, kMaxBacklog));
  if (curve()) {
    socket.set(zmq::sockopt::curve_server, true);
    socket.set(zmq::sockopt::curve_secretkey, server_secret_z85_);
  }
  const std::string endpoint = fmt::format("inproc://phasecast-monitor-{}", door_name(door));
  if (zmq_socket_monitor(socket.handle(), endpoint.c_str(), kMonitoredEvents) != 0)
    throw Error(fmt::format("cannot monitor the {} socket: {}", door_name(door), zmq_strerror(zmq_errno())));
  monitors_.push_back(std::make_unique<Monitor>(Monitor{door, zmq::socket_t(context_, zmq::socket_type::pair)}));
  monitors_.back()->pair.connect(endpoint);
}

// The sockets were made on this thread; starting the handler's is the memory barrier that
// hands them over.
void Gatekeeper::start() { thread_ = std::thread([this] { loop(); }); }

std::shared_ptr<const Gatekeeper::Keys> Gatekeeper::read_keys() const {
  auto keys = std::make_shared<Keys>();
  if (!curve()) return keys;
  keys->data = raw_keys(config_.clients);
  keys->control = raw_keys(config_.control_clients);
  if (keys->control.empty()) spdlog::warn("security.control_clients is empty: no client can use the control socket");
  return keys;
}

void Gatekeeper::reload_keys() {
  if (!curve()) return;
  auto keys = read_keys();
  spdlog::info("client keys re-read: {} client keys, {} control keys", keys->data.size(), keys->control.size());
  std::lock_guard lock(keys_mutex_);
  keys_ = std::move(keys);
}

std::int64_t Gatekeeper::established(Door d) const {
  const Tally& t = tally_[d];
  // Closed connections: those whose handshake failed, and the rest of the disconnects.
  return t.succeeded.load(std::memory_order_relaxed) -
         (t.disconnected.load(std::memory_order_relaxed) - t.failed.load(std::memory_order_relaxed));
}

std::uint64_t Gatekeeper::failed_handshakes() const {
  std::int64_t failed = 0;
  for (const Tally& t : tally_) failed += t.failed.load(std::memory_order_relaxed);
  return static_cast<std::uint64_t>(failed);
}

std::int64_t Gatekeeper::handshaking(Door d) const {
  const Tally& t = tally_[d];
  return t.accepted.load(std::memory_order_relaxed) - t.succeeded.load(std::memory_order_relaxed) -
         t.failed.load(std::memory_order_relaxed);
}

std::int64_t Gatekeeper::room_taken(Door d) {
  auto& recent = admitted_[d];
  const auto now = std::chrono::steady_clock::now();
  while (!recent.empty() && now - recent.front() > kAdmissionHolds) recent.pop_front();
  return established(d) + static_cast<std::int64_t>(recent.size());
}

std::string Gatekeeper::refusal(Door door, std::int64_t taken, int max_connections, bool curve,
                                const std::string& mechanism, const std::string& raw_key, const Keys& keys) {
  if (full(taken, max_connections))
    return fmt::format("{} connections already (zmq.max_connections = {})", taken - 1, max_connections);
  if (!curve) return {};
  if (mechanism != "CURVE") return fmt::format("mechanism {}, not CURVE", mechanism);
  if (keys.control.count(raw_key)) return {};
  if (door != kControl && keys.data.count(raw_key)) return {};
  return door == kControl ? "key not among security.control_clients"
                          : "key not among security.clients or security.control_clients";
}

void Gatekeeper::loop() {
  std::vector<zmq::pollitem_t> items = {{zap_.handle(), 0, ZMQ_POLLIN, 0}, {stop_rx_.handle(), 0, ZMQ_POLLIN, 0}};
  for (auto& m : monitors_) items.push_back({m->pair.handle(), 0, ZMQ_POLLIN, 0});
  for (;;) {
    try {
      zmq::poll(items, std::chrono::milliseconds(-1));
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) continue;
      spdlog::critical("gatekeeper: poll failed ({}); no new connection can be admitted", e.what());
      return;
    }
    if (items[1].revents & ZMQ_POLLIN) return;
    for (auto& m : monitors_) drain_monitor(*m);
    if (items[0].revents & ZMQ_POLLIN) answer_zap();
  }
}

// A monitor event is two frames: 6 bytes (uint16 event, uint32 value: the descriptor here),
// then the endpoint.
void Gatekeeper::drain_monitor(Monitor& m) {
  for (;;) {
    zmq::message_t head, endpoint;
    if (!m.pair.recv(head, zmq::recv_flags::dontwait)) return;
    if (head.more()) (void)m.pair.recv(endpoint);
    if (head.size() < sizeof(std::uint16_t)) continue;
    std::uint16_t event = 0;
    std::uint32_t value = 0;
    std::memcpy(&event, head.data(), sizeof event);
    if (head.size() >= sizeof event + sizeof value) std::memcpy(&value, head.data<char>() + sizeof event, sizeof value);
    spdlog::trace("{}: connection event {:#x} ({})", door_name(m.door), event, value);
    Tally& t = tally_[m.door];
    if (event == ZMQ_EVENT_ACCEPTED) {
      t.accepted.fetch_add(1, std::memory_order_relaxed);
    } else if (event == ZMQ_EVENT_DISCONNECTED) {
      t.disconnected.fetch_add(1, std::memory_order_relaxed);
    } else if (event == ZMQ_EVENT_HANDSHAKE_SUCCEEDED) {
      t.succeeded.fetch_add(1, std::memory_order_relaxed);
      if (!admitted_[m.door].empty()) admitted_[m.door].pop_front();  // now among the established
    } else {
      t.failed.fetch_add(1, std::memory_order_relaxed);
    }
  }
}

// A ZAP request (RFC 27): version, request id, domain, address, routing id, mechanism,
// then the credentials (CURVE: the client's 32-byte public key). The reply: version,
// request id, status code, status text, user id, metadata.
void Gatekeeper::answer_zap() {
  std::vector<zmq::message_t> req;
  for (bool more = true; more;) {
    zmq::message_t part;
    if (!zap_.recv(part, zmq::recv_flags::dontwait)) break;
    more = part.more();
    req.push_back(std::move(part));
  }
  if (req.size() < 6) return;  // not from libzmq: nothing to answer on a REP that got half a request
  const std::string domain = req[2].to_string(), mechanism = req[5].to_string();
  const std::string key = req.size() > 6 && mechanism == "CURVE" ? req[6].to_string() : std::string();
  Door door = kDoors;
  for (int d = 0; d < kDoors; ++d)
    if (domain == door_name(static_cast<Door>(d))) door = static_cast<Door>(d);
  for (auto& m : monitors_) drain_monitor(*m);  // the room taken, as of now
  std::shared_ptr<const Keys> keys;
  {
    std::lock_guard lock(keys_mutex_);
    keys = keys_;
  }
  const std::int64_t taken = door == kDoors ? 0 : room_taken(door) + 1;
  const std::string why = door == kDoors ? "unknown ZAP domain"
                                         : refusal(door, taken, config_.max_connections, curve(), mechanism, key, *keys);
  zap_.send(zmq::str_buffer("1.0"), zmq::send_flags::sndmore);
  zap_.send(req[1], zmq::send_flags::sndmore);
  zap_.send(zmq::buffer(std::string_view(why.empty() ? "200" : "400")), zmq::send_flags::sndmore);
  zap_.send(zmq::buffer(why.empty() ? std::string("OK") : why), zmq::send_flags::sndmore);
  zap_.send(zmq::buffer(key.empty() ? std::string() : z85_of(key)), zmq::send_flags::sndmore);
  zap_.send(zmq::message_t(), zmq::send_flags::none);
  if (why.empty()) admitted_[door].push_back(std::chrono::steady_clock::now());
  if (why.empty() || door == kDoors) return;
  (full(taken, config_.max_connections) ? refused_full_ : refused_key_).fetch_add(1, std::memory_order_relaxed);
  log_refusal(door, req[3].to_string(), key, why);
}

void Gatekeeper::log_refusal(Door door, const std::string& peer, const std::string& raw_key, const std::string& why) {
  const auto now = std::chrono::steady_clock::now();
  ++unlogged_[door];
  if (now - last_logged_[door] < kLogEvery) return;
  spdlog::warn("{}: refused a connection from {} (key {}): {}{}", door_name(door), peer.empty() ? "?" : peer,
               z85_of(raw_key), why,
               unlogged_[door] > 1 ? fmt::format("; {} refused since the last such line", unlogged_[door]) : "");
  last_logged_[door] = now;
  unlogged_[door] = 0;
}

}  // namespace phasecast::daemon
