/// @file
/// The CLI's side of the wire: ZeroMQ sockets towards phasecastd (tools only; the
/// engine in lib/ has no sockets) and the recording file that listen writes and
/// replay plays back.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>
#include <zmq.hpp>

#include "phasecast/proto/curve.h"
#include "phasecast/proto/messages.h"

namespace phasecast::cli {

/// Default endpoints of docs/protocol.md, as seen by a client.
inline constexpr const char* kPoseEndpoint = "tcp://127.0.0.1:5555";
inline constexpr const char* kForecastEndpoint = "tcp://127.0.0.1:5556";
inline constexpr const char* kControlEndpoint = "tcp://127.0.0.1:5557";

/// A client's CurveZMQ keys (docs/protocol.md, "Security"): the daemon's public key and the
/// client's own pair. Default-constructed: plain text.
struct ClientKeys {
  std::string server_public;     ///< Z85; empty: no CURVE
  proto::CurveCertificate own;   ///< the client's pair
  bool curve() const { return !server_public.empty(); }
  /// From the daemon's public certificate and the client's secret one; both or neither
  /// (Error otherwise, or naming the file that fails).
  static ClientKeys from_files(const std::string& server_certificate, const std::string& own_certificate);
  /// Make `socket` a CURVE client of the daemon (before it connects); nothing in plain text.
  void apply(zmq::socket_t& socket) const;
};

/// A publisher connected to the daemon's pose SUB that returns only once the daemon's
/// subscription has arrived (an XPUB sees it), so no first frame is lost to ZeroMQ's
/// slow-joiner window. Throws Error if nothing subscribes within `timeout`.
zmq::socket_t connect_pose_publisher(zmq::context_t& ctx, const std::string& endpoint,
                                     std::chrono::milliseconds timeout, const ClientKeys& keys = {},
                                     int sndhwm = 1000000);

/// A subscriber to `prefixes` on the daemon's forecast PUB (reconnects by itself).
zmq::socket_t connect_subscriber(zmq::context_t& ctx, const std::string& endpoint,
                                 const std::vector<std::string>& prefixes, const ClientKeys& keys = {});

/// One control request; nullopt if no reply within `timeout` (the daemon is not
/// running or busy, or it did not let this client's key in). A bad reply throws Error.
std::optional<proto::ControlReply> control_request(zmq::context_t& ctx, const std::string& endpoint,
                                                   const proto::ControlRequest& request,
                                                   std::chrono::milliseconds timeout, const ClientKeys& keys = {});

/// Wait until `socket` has a message or `timeout` passes; false on timeout or on a
/// signal (then g_stop tells which).
bool wait_readable(zmq::socket_t& socket, std::chrono::milliseconds timeout);

/// Every frame of the next message, if one is waiting (empty otherwise).
std::vector<zmq::message_t> receive_multipart(zmq::socket_t& socket);

/// Send a two-frame message (topic, payload).
void send_message(zmq::socket_t& socket, std::string_view topic,
                  std::span<const std::uint8_t> payload);

/// Send `frame` on its stream's pose topic (proto::pose_topic).
void send_pose(zmq::socket_t& socket, const proto::PoseFrame& frame);

/// Set by SIGINT/SIGTERM once install_stop_handler() ran; long-running commands poll it.
extern std::atomic<bool> g_stop;
void install_stop_handler();

// ---- Recordings ----------------------------------------------------------------
//
// A recording is a msgpack stream: a header map {"magic": "phasecast-recording",
// "format": 1, "channels": [names], "producer": str}, then one array per message,
// [kind, wall_s, topic, payload]: kind "pose" (payload a pose frame) or "forecast"
// (payload a forecast, whose `q` holds the frame it followed). Appending needs no
// index, and a recording cut short by a crash is readable up to its last whole record.

class RecordingWriter {
 public:
  RecordingWriter(const std::filesystem::path& path, const std::vector<std::string>& channels);
  void write(std::string_view kind, double wall_s, std::string_view topic,
             std::span<const std::uint8_t> payload);
  std::uint64_t records() const { return records_; }

 private:
  std::filesystem::path path_;
  std::ofstream out_;
  std::uint64_t records_ = 0;
};

/// The pose frames of a recording, per stream, in recorded order.
struct RecordedFrame {
  std::uint64_t seq = 0;
  double t = 0.0;         ///< seconds, source clock
  std::vector<double> q;  ///< degrees, in `channels` order (NaN = unobserved)
  std::optional<proto::RootWire> root;  ///< the body root's pose, when the frame carried it
};
struct Recording {
  std::vector<std::string> channels;  ///< may be empty (then q is in the model's order)
  std::map<std::string, std::vector<RecordedFrame>> streams;
  std::uint64_t forecasts = 0, poses = 0;
};
/// Read a recording; throws Error naming the file and the record that is malformed.
Recording read_recording(const std::filesystem::path& path);
/// True if the file starts like a recording (replay tells them from AMC files).
bool is_recording(const std::filesystem::path& path);

}  // namespace phasecast::cli
