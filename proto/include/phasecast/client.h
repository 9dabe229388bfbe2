/// @file
/// The C++ client of phasecastd (`find_package(phasecast)`, target `phasecast::client`, or
/// pkg-config `phasecast`): the three roles of docs/protocol.md over ZeroMQ, on proto/'s
/// codecs.
///
///   - Subscriber: the daemon's forecasts, one stream, some or all, with the channel and
///     joint names to look them up by.
///   - Source: one stream's pose frames, seq and t kept increasing.
///   - Control: status, reset and reload, each with a timeout.
///
/// Endpoints not given are PHASECAST_ENDPOINTS's ("pose=tcp://10.0.0.5:5555,forecast=...,
/// control=...", as every phasecast tool reads it), else the daemon's defaults. Below the
/// roles are the socket helpers they are made of, which the phasecast tools use too.
///
/// Errors: a caller's bad argument throws std::invalid_argument naming the value; the
/// daemon's silence TimeoutError; its refusal ControlError; a message this client cannot
/// read ProtocolError; all but the first derive from phasecast::Error.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>
#include <zmq.hpp>

#include "phasecast/error.h"
#include "phasecast/proto/curve.h"
#include "phasecast/proto/messages.h"

namespace phasecast::client {

// ---- Endpoints and keys --------------------------------------------------------------

/// The daemon's default endpoints (its config's [endpoints]), as a client on the same host sees them.
inline constexpr const char* kPoseEndpoint = "tcp://127.0.0.1:5555";
inline constexpr const char* kForecastEndpoint = "tcp://127.0.0.1:5556";
inline constexpr const char* kControlEndpoint = "tcp://127.0.0.1:5557";

enum class Role { kPose, kForecast, kControl };

/// The daemon's endpoint for `role`: PHASECAST_ENDPOINTS's entry, else the default. Throws
/// Error naming an entry that is not `pose=`, `forecast=` or `control=<endpoint>`.
std::string endpoint_of(Role role);

/// A client's CurveZMQ keys (docs/protocol.md, "Security"): the daemon's public key and the
/// client's own pair. Default-constructed: plain text.
struct Keys {
  std::string server_public;   ///< Z85; empty: no CURVE
  proto::CurveCertificate own;  ///< the client's pair
  bool curve() const { return !server_public.empty(); }
  /// From the daemon's public certificate file and the client's secret one (`phasecast
  /// keygen`); both or neither. Throws Error naming the file that fails.
  static Keys from_files(const std::string& server_certificate, const std::string& own_certificate);
  /// Make `socket` a CURVE client of the daemon (before it connects); nothing in plain text.
  void apply(zmq::socket_t& socket) const;
};

/// The daemon did not answer in time (not running, busy, or not letting this key in).
class TimeoutError : public Error {
 public:
  using Error::Error;
};
/// The daemon refused a control request: `what()` holds the command and its reply's error.
class ControlError : public Error {
 public:
  using Error::Error;
};
/// A message this client cannot read: another protocol version, or not what docs/protocol.md says.
class ProtocolError : public Error {
 public:
  using Error::Error;
};

/// The ZeroMQ context the roles use when given none (one per process, as pyzmq's instance()).
zmq::context_t& default_context();

// ---- Control -------------------------------------------------------------------------

class Control {
 public:
  /// `endpoint` empty: endpoint_of(Role::kControl). Nothing is sent until a request.
  explicit Control(std::string endpoint = {}, std::chrono::milliseconds timeout = std::chrono::seconds(3),
                   Keys keys = {}, zmq::context_t& context = default_context());

  /// What the daemon serves (its channels, joints, skeletons) and each stream's state.
  proto::DaemonStatus status();
  /// Forget `stream` (its state, last seq and t); whether it existed.
  bool reset(const std::string& stream);
  /// Reload the configured model, or `model` from the daemon's models directory; `force`
  /// lets a model of other channels replace the served one. The path now served.
  std::string reload(const std::string& model = {}, bool force = false,
                     std::chrono::milliseconds timeout = std::chrono::seconds(30));
  const std::string& endpoint() const { return endpoint_; }

 private:
  proto::ControlReply request(const proto::ControlRequest& request, std::chrono::milliseconds timeout);
  zmq::context_t* context_;
  std::string endpoint_;
  std::chrono::milliseconds timeout_;
  Keys keys_;
};

// ---- Forecasts -----------------------------------------------------------------------

/// The names a forecast's columns have, from the daemon's status.
struct Names {
  std::vector<std::string> channels;  ///< of `mean` and `std`, in order
  std::vector<std::string> joints;    ///< of `position`, on the model's skeleton
  std::map<std::string, std::vector<std::string>> skeletons;  ///< a frame's `skeleton` -> its joints
};

/// A channel at one step, degrees.
struct Angle {
  float mean_deg = 0.0f;
  float std_deg = 0.0f;
};
/// A point at one step in the capture's world frame, metres; std per world axis (0 when
/// the daemon does not publish it).
struct Point {
  std::array<float, 3> mean_m{};
  std::array<float, 3> std_m{};
};

/// One forecast of one stream: steps k = 1..steps() at t + k dt, looked up by name.
class Forecast {
 public:
  Forecast(proto::ForecastMessage message, std::shared_ptr<const Names> names);

  /// Every key as the wire has it (docs/protocol.md): the flat step-major blocks.
  const proto::ForecastMessage& message() const { return message_; }
  const std::string& stream() const { return message_.stream; }
  const std::string& status() const { return message_.status; }  ///< warming, tracking or lost
  int steps() const { return message_.n; }
  /// The time, on the source's clock, that `step` (1..steps()) forecasts, seconds.
  double t_of(int step) const;

  /// Channel `name` at `step`. Throws std::out_of_range for a step or a name not served.
  Angle channel(int step, std::string_view name) const;
  /// Joint `name`'s position at `step` (on the skeleton the frame named, else the model's).
  /// Throws std::out_of_range when the forecast carries no positions, or for the step or name.
  Point joint(int step, std::string_view name) const;
  /// Joint `name` at t, the frame's own time (`position_now`; its std is 0: the frame was
  /// observed). Throws std::out_of_range when the forecast carries none, or for the name.
  Point joint_now(std::string_view name) const;
  /// The body root at `step`. Throws std::out_of_range when the forecast carries no root.
  Point root(int step) const;

  /// The joints this forecast's positions are of (empty when unknown or none).
  const std::vector<std::string>& joints() const;
  const std::vector<std::string>& channels() const;

 private:
  std::size_t step_index(int step) const;  // 0-based, or std::out_of_range
  std::size_t joint_index(std::string_view name) const;  // in joints(), below p, or std::out_of_range
  proto::ForecastMessage message_;
  std::shared_ptr<const Names> names_;
};

struct SubscriberOptions {
  std::string endpoint;              ///< empty: endpoint_of(Role::kForecast)
  std::vector<std::string> streams;  ///< exactly these streams; empty: every stream
  /// Asked for the names at start; empty: endpoint_of(Role::kControl); "-": not asked (the
  /// status topic brings them within a second).
  std::string control;
  std::chrono::milliseconds names_timeout = std::chrono::seconds(1);
  Keys keys;
};

/// The daemon's forecasts. ZeroMQ reconnects by itself when the daemon restarts.
class Subscriber {
 public:
  explicit Subscriber(SubscriberOptions options = {}, zmq::context_t& context = default_context());

  /// The next forecast of the streams asked for, or nullopt after `timeout`. The status
  /// messages in between refresh names() and status(). Throws ProtocolError for a message
  /// it cannot read (another protocol version).
  std::optional<Forecast> next(std::chrono::milliseconds timeout);
  /// The latest status the daemon sent (or answered at start); null before the first.
  const proto::DaemonStatus* status() const { return status_ ? &*status_ : nullptr; }
  std::shared_ptr<const Names> names() const { return names_; }

 private:
  void take_status(proto::DaemonStatus status);
  std::optional<Forecast> forecast_of(std::string_view topic, std::span<const std::uint8_t> payload);
  std::vector<std::string> wanted_;  // exact topics (ZeroMQ matches prefixes); empty: all
  zmq::socket_t socket_;
  std::shared_ptr<const Names> names_;
  std::optional<proto::DaemonStatus> status_;
};

// ---- Source --------------------------------------------------------------------------

struct SourceOptions {
  std::string endpoint;               ///< empty: endpoint_of(Role::kPose)
  std::vector<std::string> channels;  ///< the names of every array sent; empty: the model's order
  std::string skeleton;               ///< the daemon's skeleton to place the positions on; empty: the model's
  /// How long the constructor waits for the daemon's subscription (none: TimeoutError),
  /// so that no first frame is lost to ZeroMQ's slow-joiner window.
  std::chrono::milliseconds connect_timeout = std::chrono::seconds(5);
  Keys keys;
};

/// One stream's pose frames.
class Source {
 public:
  explicit Source(std::string stream, SourceOptions options = {}, zmq::context_t& context = default_context());

  /// Send one frame: `q_deg` in degrees (NaN: unobserved) in the options' channel order;
  /// `t_s` its capture time (none: seconds since the source started); `root` the body
  /// root's world pose. Its seq. Throws std::invalid_argument, before sending anything,
  /// for a t that does not increase, an infinite angle or a count that does not match
  /// the channels.
  std::uint64_t send(std::span<const double> q_deg, std::optional<double> t_s = {},
                     const std::optional<proto::RootWire>& root = {});
  /// The same by channel name: the channels not named are unobserved.
  std::uint64_t send(const std::map<std::string, double>& q_deg_by_channel, std::optional<double> t_s = {},
                     const std::optional<proto::RootWire>& root = {});
  const std::string& stream() const { return frame_.stream; }

 private:
  std::uint64_t send_frame(std::optional<double> t_s, const std::optional<proto::RootWire>& root);
  proto::PoseFrame frame_;  // before socket_: checked before connecting
  zmq::socket_t socket_;
  std::optional<double> last_t_s_;
  std::chrono::steady_clock::time_point start_;
};

// ---- Socket helpers (what the roles are made of) -------------------------------------

/// A publisher connected to the daemon's pose socket that returns only once the daemon's
/// subscription has arrived (an XPUB sees it), so no first frame is lost. Throws
/// TimeoutError if nothing subscribes within `timeout`, or sooner once `*stop` is set.
zmq::socket_t connect_pose_publisher(zmq::context_t& context, const std::string& endpoint,
                                     std::chrono::milliseconds timeout, const Keys& keys = {},
                                     const std::atomic<bool>* stop = nullptr, int sndhwm = 1000000);

/// A subscriber to `prefixes` on the daemon's forecast socket (reconnects by itself).
zmq::socket_t connect_subscriber(zmq::context_t& context, const std::string& endpoint,
                                 const std::vector<std::string>& prefixes, const Keys& keys = {});

/// One control request; nullopt if no reply within `timeout`. A reply that is not one
/// throws ProtocolError.
std::optional<proto::ControlReply> control_request(zmq::context_t& context, const std::string& endpoint,
                                                   const proto::ControlRequest& request,
                                                   std::chrono::milliseconds timeout, const Keys& keys = {});

/// Wait until `socket` has a message or `timeout` passes; false on timeout or on a signal.
bool wait_readable(zmq::socket_t& socket, std::chrono::milliseconds timeout);

/// Every frame of the next message, if one is waiting (empty otherwise).
std::vector<zmq::message_t> receive_multipart(zmq::socket_t& socket);

/// Send a two-frame message (topic, payload).
void send_message(zmq::socket_t& socket, std::string_view topic, std::span<const std::uint8_t> payload);

/// Send `frame` on its stream's pose topic (proto::pose_topic).
void send_pose(zmq::socket_t& socket, const proto::PoseFrame& frame);

}  // namespace phasecast::client
