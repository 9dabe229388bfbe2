/// @file
/// Who may connect to phasecastd's public sockets, and how many at a time.
///
/// The gatekeeper is ZeroMQ's ZAP handler (RFC 27, inproc://zeromq.zap.01) on its own
/// thread. ZeroMQ asks it about every connection's handshake on a guarded socket, with or
/// without CURVE, and it answers from two things:
///   - room: the socket's established connections, and those let in within the last
///     second whose handshake has not yet completed, must not exceed zmq.max_connections.
///     A connection still in its handshake, or refused, takes no room: a crowd of refused
///     clients retrying cannot keep out one that fits;
///   - the key, when CURVE is on: a connection to pose or forecast must present a key of
///     security.clients or security.control_clients; one to control, of control_clients.
/// A connection that never finishes its handshake is closed after zmq.handshake_timeout_ms
/// by ZeroMQ itself, so a silent peer holds its file descriptor for a bounded time.
///
/// Thread use: guard(), start(), reload_keys() and counts() on the main thread; the
/// handler thread owns the ZAP and monitor sockets once started. The key lists are swapped
/// whole under a mutex (reload), the counters are atomics.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "config.h"

namespace phasecast::daemon {

class Gatekeeper {
 public:
  enum Door : int { kPose = 0, kForecast, kControl, kDoors };
  static const char* door_name(Door d);

  /// Binds the ZAP endpoint of `context` (before any guarded socket binds) and, with
  /// CURVE on, reads the daemon's secret certificate and the client lists: Error names
  /// the file that fails.
  Gatekeeper(zmq::context_t& context, const DaemonConfig& config);
  ~Gatekeeper();
  Gatekeeper(const Gatekeeper&) = delete;
  Gatekeeper& operator=(const Gatekeeper&) = delete;

  /// Before `socket` binds: its door's ZAP domain, the handshake timeout, the CURVE server
  /// role and key, and a monitor that counts its connections.
  void guard(zmq::socket_t& socket, Door door);
  /// Start answering handshakes (after every guard()).
  void start();
  /// Re-read the client certificate lists (SIGHUP). On Error the lists in force stay.
  void reload_keys();

  bool curve() const { return !server_secret_z85_.empty(); }
  /// Connections through their handshake and still open.
  std::int64_t established(Door d) const;
  /// Connections accepted and not yet through their handshake (nor closed).
  std::int64_t handshaking(Door d) const;
  std::uint64_t refused_full() const { return refused_full_.load(std::memory_order_relaxed); }
  std::uint64_t refused_key() const { return refused_key_.load(std::memory_order_relaxed); }
  std::uint64_t failed_handshakes() const;  ///< every door's, refused ones included

  /// The raw 32-byte keys let in on each door; what answer() checks against.
  struct Keys {
    std::set<std::string> data, control;  // raw keys; control keys also open pose and forecast
  };
  /// What the handler answers a handshake: empty if it may proceed, else why not.
  /// `taken` is the room taken on the door, this connection included.
  static bool full(std::int64_t taken, int max_connections) { return taken > max_connections; }
  static std::string refusal(Door door, std::int64_t taken, int max_connections, bool curve,
                             const std::string& mechanism, const std::string& raw_key, const Keys& keys);

 private:
  struct Monitor;
  /// Each door's connections, from its monitor's events (handler thread writes, any reads).
  /// Every accepted connection ends with one disconnect, after exactly one of: a completed
  /// handshake, or a failed one (refused, wrong mechanism or key, timed out).
  struct Tally {
    std::atomic<std::int64_t> accepted{0}, succeeded{0}, failed{0}, disconnected{0};
  };
  void loop();
  std::int64_t room_taken(Door d);  // established + let in recently, not yet succeeded
  void drain_monitor(Monitor& m);
  void answer_zap();
  std::shared_ptr<const Keys> read_keys() const;
  void log_refusal(Door door, const std::string& peer, const std::string& raw_key, const std::string& why);

  const DaemonConfig& config_;
  zmq::context_t& context_;
  std::string server_secret_z85_;  // empty: no CURVE
  zmq::socket_t zap_;              // REP on inproc://zeromq.zap.01
  zmq::socket_t stop_tx_, stop_rx_;
  std::vector<std::unique_ptr<Monitor>> monitors_;
  mutable std::mutex keys_mutex_;
  std::shared_ptr<const Keys> keys_;
  std::array<Tally, kDoors> tally_;
  /// Per door, when each recent admission was answered: it takes room until its handshake
  /// succeeds (the oldest is retired on each success) or a second has passed.
  std::array<std::deque<std::chrono::steady_clock::time_point>, kDoors> admitted_;  // handler thread
  std::atomic<std::uint64_t> refused_full_{0}, refused_key_{0};
  std::array<std::chrono::steady_clock::time_point, kDoors> last_logged_{};  // handler thread
  std::array<std::uint64_t, kDoors> unlogged_{};                             // handler thread
  std::thread thread_;
};

}  // namespace phasecast::daemon
