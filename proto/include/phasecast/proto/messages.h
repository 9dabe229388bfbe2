/// @file
/// The wire messages of phasecastd (docs/protocol.md, version 1) and their msgpack codecs.
///
/// Every data message is two ZeroMQ frames: a topic (`pose/<stream>`,
/// `forecast/<stream>`) and a msgpack map with string keys; unknown keys are ignored.
/// Decoding validates everything the protocol lists that can be checked from one
/// message and returns a typed error; it never throws and never reads past the buffer.
/// Checks that need a stream's history (seq and t increasing, the model's channel
/// count) belong to the daemon.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace phasecast::proto {

inline constexpr int kVersion = 1;
inline constexpr std::size_t kDefaultMaxPayload = 1 << 20;  ///< 1 MiB

/// A joint angle beyond this magnitude, degrees, means nothing about a pose (a wrapped
/// angle is at most a few turns): the daemon takes it as unobserved for that frame.
inline constexpr double kMaxAbsAngleDeg = 1e5;
/// The most entries a pose frame's `q` (or `channels`) may hold: a frame with more is
/// refused unread (`oversized`), so that decoding one costs little whatever it holds.
inline constexpr std::size_t kMaxPoseValues = 4096;

/// The body root's world pose a pose frame may carry (key `root`): the source's world
/// frame, right-handed, with the model's up axis (Y for CMU and BVH captures).
struct RootWire {
  std::array<double, 3> position_m{};                   ///< `position_m`
  std::array<double, 4> quat_xyzw{0.0, 0.0, 0.0, 1.0};  ///< `quat_xyzw`: body root to world, unit
};

/// Pose frame, topic `pose/<stream>`.
struct PoseFrame {
  std::string stream;
  std::uint64_t seq = 0;
  double t = 0.0;                     ///< capture time, seconds (source clock)
  std::vector<double> q;              ///< D joint angles, degrees; NaN = unobserved
  std::optional<std::vector<std::string>> channels;  ///< names, when the source sends them
  std::optional<RootWire> root;       ///< the body root's pose, when the source sends it (normalised)
  /// `skeleton`: the daemon's skeleton (`[skeletons]`) its positions are placed on; absent:
  /// the model's own. A name by valid_name's rule.
  std::optional<std::string> skeleton;
};

/// Forecast, topic `forecast/<stream>`; one per accepted pose frame.
struct ForecastMessage {
  std::string stream;
  std::uint64_t seq = 0;  ///< of the pose frame it follows
  double t = 0.0;         ///< of that frame, seconds
  double dt = 0.0;        ///< seconds between steps
  int n = 0;              ///< steps
  int d = 0;              ///< channels per step
  std::vector<float> mean;  ///< n * d, degrees, step-major (step k at t + k dt)
  std::vector<float> std;   ///< n * d, degrees
  double phase = 0.0;       ///< radians in [0, 2 pi)
  double omega = 0.0;       ///< rad/s
  std::vector<double> style;
  std::string status;       ///< warming, tracking or lost
  /// Key `q`: the frame this forecast follows, as the daemon
  /// used it (d values in the model's channel order, degrees, NaN = unobserved), so a
  /// subscriber can score forecasts and a recording of forecasts can be replayed.
  std::vector<double> observed;
  // The 3D blocks (forecast.outputs), step-major, metres and radians; empty when not sent.
  std::vector<float> root_position;      ///< `root_position`: n * 3, the body root's world position
  std::vector<float> root_position_std;  ///< `root_position_std`: n * 3, its std per world axis
  std::string skeleton;                  ///< `skeleton`: the frame's, when it named one (positions on it)
  std::vector<float> root_heading;       ///< `root_heading`: n, about the up axis
  std::vector<float> root_heading_std;   ///< `root_heading_std`: n
  int p = 0;                             ///< `p`: joints per step (status `joints` names them)
  std::vector<float> position;           ///< `position`: n * p * 3, every joint's world position
  std::vector<float> position_std;       ///< `position_std`: n * p * 3, their std per world axis
  std::vector<float> position_now;       ///< `position_now`: p * 3, every joint at t (the frame's own time)
};

/// Why a message was rejected; the daemon counts drops per reason.
enum class DecodeError {
  kOversized,        ///< payload larger than the configured limit
  kWrongFrameCount,  ///< not exactly two ZeroMQ frames
  kNotMsgpack,       ///< not valid msgpack (or trailing bytes)
  kTruncated,        ///< msgpack that ends early
  kNotAMap,
  kMissingKey,
  kWrongType,        ///< e.g. a float or negative seq
  kUnknownVersion,
  kInvalidStream,    ///< not [A-Za-z0-9_.-]{1,64}
  kTopicMismatch,    ///< topic stream differs from the payload's, or a wrong topic prefix
  kNonFinite,        ///< +-inf in q, t NaN or inf
  kBadValue,         ///< e.g. n * d not matching the arrays
};

/// Stable name of a reason, for counters and logs ("not_msgpack", ...).
const char* to_string(DecodeError e);

struct Rejection {
  DecodeError reason;
  std::string detail;  ///< human-readable: which key, what was expected
};

template <typename T>
using Decoded = std::variant<T, Rejection>;

/// A stream id or a skeleton name: `[A-Za-z0-9_.-]{1,64}`.
bool valid_name(std::string_view id);

/// Why a pose frame's root would be refused (a position not finite, a quaternion whose
/// norm is not 1 within 0.01), or nullopt: what the decoder checks, for a source to check first.
std::optional<Rejection> check_root(const RootWire& root);

/// Decodes pose frames one after another into the same buffers: after the first frames
/// it allocates nothing (the msgpack zone, the stream id, `q` and the channel names keep
/// their memory). One per thread: the daemon has one per worker.
class PoseDecoder {
 public:
  PoseDecoder();
  ~PoseDecoder();
  PoseDecoder(PoseDecoder&&) noexcept;
  PoseDecoder& operator=(PoseDecoder&&) noexcept;

  /// Decode a pose frame from its topic and payload into frame(); nullopt if it is good.
  std::optional<Rejection> decode(std::string_view topic, std::span<const std::uint8_t> payload,
                                  std::size_t max_payload = kDefaultMaxPayload);
  /// The last frame decoded, valid until the next decode (meaningless after a rejection).
  const PoseFrame& frame() const { return frame_; }

 private:
  friend Decoded<PoseFrame> decode_pose(std::string_view, std::span<const std::uint8_t>,
                                        std::size_t);
  struct Scratch;  // the msgpack zone (msgpack stays out of this header)
  std::unique_ptr<Scratch> scratch_;
  PoseFrame frame_;
  std::vector<std::string> spare_names_;  // frame_.channels' memory while a frame has none
};

/// Decode one pose frame from its topic and payload (a PoseDecoder of its own).
Decoded<PoseFrame> decode_pose(std::string_view topic, std::span<const std::uint8_t> payload,
                               std::size_t max_payload = kDefaultMaxPayload);
std::vector<std::uint8_t> encode_pose(const PoseFrame& frame);
std::string pose_topic(std::string_view stream);
/// The stream id of a pose topic ("pose/<stream>" -> "<stream>"), or empty if it is not one.
std::string_view pose_topic_stream(std::string_view topic);

Decoded<ForecastMessage> decode_forecast(std::string_view topic, std::span<const std::uint8_t> payload,
                                         std::size_t max_payload = 64 << 20);
std::vector<std::uint8_t> encode_forecast(const ForecastMessage& forecast);
std::string forecast_topic(std::string_view stream);

/// A forecast to encode straight from the estimator's buffers (no copies into vectors).
struct ForecastView {
  std::string_view stream;
  std::uint64_t seq = 0;
  double t = 0.0, dt = 0.0;     ///< seconds
  int n = 0, d = 0;
  std::span<const float> mean;  ///< n * d, degrees, step-major
  std::span<const float> std;   ///< n * d, degrees
  double phase = 0.0;           ///< radians in [0, 2 pi)
  double omega = 0.0;           ///< rad/s
  std::span<const double> style;
  std::string_view status;
  std::span<const double> observed;  ///< d, degrees (float64, so a recording replays exactly); empty: no `q`
  // The 3D blocks (ForecastMessage): an empty span leaves its key out.
  std::span<const float> root_position, root_position_std, root_heading, root_heading_std;
  int p = 0;
  std::span<const float> position, position_std;
  std::string_view skeleton;  ///< empty: no `skeleton` key
  std::span<const float> position_now;  ///< p * 3 (with `position`)
};
/// Encode into `out` (overwritten; a buffer that held a forecast of this size is reused
/// as it is: no allocation, no clearing).
void encode_forecast(const ForecastView& forecast, std::vector<std::uint8_t>& out);

/// Topic of the daemon's once-a-second status message on the forecast socket.
inline constexpr std::string_view kStatusTopic = "status";

/// One stream as the daemon reports it.
struct StreamStatus {
  std::string stream;
  std::uint64_t frames = 0;     ///< accepted pose frames
  std::uint64_t forecasts = 0;  ///< forecasts published
  std::uint64_t dropped = 0;    ///< frames dropped as bad input (by reason: the totals)
  std::uint64_t last_seq = 0;
  double last_t = 0.0;          ///< seconds, source clock
  double idle_s = 0.0;          ///< wall seconds since its last accepted frame
  std::string status;           ///< warming, tracking or lost
  double phase = 0.0;           ///< rad
  double omega = 0.0;           ///< rad/s
  std::string error;            ///< last per-stream error (e.g. a channel-name mismatch), or empty
  std::uint64_t restarts = 0;   ///< times its source restarted (seq and t far back) and it started afresh
  /// The model's channels no frame of the stream has named (a source that does not track
  /// fingers or toes): they are unobserved. Empty once every channel has been sent.
  std::vector<std::string> channels_never_sent;
};

/// One of the daemon's latest dropped messages, for `ctl status` to say why frames are
/// refused even when no stream exists to carry the error (a wrong channel set on every frame).
struct RecentDrop {
  std::string stream;  ///< from the topic, or empty
  std::string reason;  ///< a `dropped` reason name
  std::string detail;
  double age_s = 0.0;  ///< wall seconds since it was dropped
};

/// Daemon-wide status: topic `status` once a second, and the reply to `{"cmd": "status"}`.
struct DaemonStatus {
  double uptime_s = 0.0;
  std::string model;            ///< path of the model being served
  std::vector<std::string> channels;  ///< its channel names: the order of `q`, `mean`, `std`
  std::vector<std::string> joints;    ///< the joints of `position`, in order (empty: no positions served)
  /// `skeletons`: name -> its joints, for a frame that names one (`[skeletons]`; empty: none)
  std::map<std::string, std::vector<std::string>> skeletons;
  int threads = 0;              ///< worker threads
  std::uint64_t frames_in = 0;  ///< pose messages received (good and bad)
  std::uint64_t forecasts_out = 0;
  std::uint64_t streams_created = 0;
  std::uint64_t streams_expired = 0;  ///< dropped after the idle timeout
  std::uint64_t max_streams = 0;      ///< the daemon-wide stream limit (streams.max_streams)
  std::uint64_t restarts = 0;         ///< streams started afresh on a restarted source
  std::uint64_t values_out_of_range = 0;  ///< angles beyond kMaxAbsAngleDeg, taken as unobserved
  std::uint64_t rss_bytes = 0;        ///< the daemon's resident memory
  bool curve = false;                 ///< CurveZMQ on every public socket
  /// socket (pose, forecast, control) -> connections through their handshake; handshaking ->
  /// connections of any socket accepted and not yet through it
  std::map<std::string, std::uint64_t> connections;
  /// why -> connections refused at their handshake: limit (zmq.max_connections), key
  /// (not an allowed CURVE key), handshake_failed (every failed handshake, the refused included)
  std::map<std::string, std::uint64_t> connections_refused;
  std::map<std::string, std::uint64_t> dropped;  ///< reason name -> messages dropped
  std::vector<RecentDrop> recent_drops;          ///< the latest kRecentDrops, newest first
  std::vector<StreamStatus> streams;

  static constexpr std::size_t kRecentDrops = 8;
};
std::vector<std::uint8_t> encode_status(const DaemonStatus& status);
Decoded<DaemonStatus> decode_status(std::span<const std::uint8_t> payload,
                                    std::size_t max_payload = 64 << 20);

/// Control request `{"cmd": "status" | "reset" | "reload", "stream": s}`; `reload` may
/// name a model file in `model` (default: the configured one).
struct ControlRequest {
  std::string cmd;
  std::optional<std::string> stream;
  std::optional<std::string> model;
  bool force = false;  ///< reload: a model of another channel layout may replace the served one
};
Decoded<ControlRequest> decode_control(std::span<const std::uint8_t> payload,
                                       std::size_t max_payload = kDefaultMaxPayload);
std::vector<std::uint8_t> encode_control(const ControlRequest& request);

/// Control reply: `ok`, `error` when not ok, and what the command reports
/// (`status` for status, `existed` for reset, `model` for reload).
struct ControlReply {
  bool ok = true;
  std::string error;
  std::optional<DaemonStatus> status;
  std::optional<bool> existed;
  std::optional<std::string> model;
  std::optional<bool> channels_changed;  ///< reload: the new model's channels differ (forced)
};
std::vector<std::uint8_t> encode_control_reply(const ControlReply& reply);
Decoded<ControlReply> decode_control_reply(std::span<const std::uint8_t> payload,
                                           std::size_t max_payload = 64 << 20);

}  // namespace phasecast::proto
