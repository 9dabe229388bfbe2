/// @file
/// The daemon's per-stream logic without sockets: decode and check a pose message,
/// run the stream's estimator, encode its forecast. One StreamTable per worker thread
/// owns its streams outright (no lock); the ServingModel it reads is immutable and shared.
#pragma once

#include <array>
#include <atomic>
#include <cmath>
#include <limits>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "config.h"
#include "outputs.h"
#include "phasecast/basis.h"
#include "phasecast/estimator.h"
#include "phasecast/model.h"
#include "phasecast/reference_angles.h"
#include "phasecast/proto/messages.h"

namespace phasecast::daemon {

using Clock = std::chrono::steady_clock;

/// Why the daemon dropped a pose message: the codec's reasons, then the checks that
/// need a stream's history or the model. Names are stable (status counters, logs).
enum class Drop : int {
  // The codec's reasons (proto::DecodeError, mapped by drop_of), with its names.
  kOversized,
  kWrongFrameCount,
  kNotMsgpack,
  kTruncated,
  kNotAMap,
  kMissingKey,
  kWrongType,
  kUnknownVersion,
  kInvalidStream,
  kTopicMismatch,
  kNonFinite,
  kBadValue,
  // Checks against the stream and the model.
  kWrongChannelCount,  ///< q has not the model's D values (and no `channels`)
  kChannelMismatch,    ///< `channels` names a channel the model lacks, one twice, or none
  kSeqNotIncreasing,
  kTimeNotIncreasing,
  kTooManyStreams,  ///< a new stream beyond streams.max_streams, or beyond the creation rate
  kImplausibleJump,  ///< t or seq far ahead of the stream's last (refused; the mark is kept)
  kUnknownSkeleton,  ///< `skeleton` names none of [skeletons]
  kOverloaded,      ///< a worker's queue was full (counted by the receiver)
  kInternal,        ///< the estimator threw: a bug; the stream is reset
  kCount
};
inline constexpr int kDropReasons = static_cast<int>(Drop::kCount);
Drop drop_of(proto::DecodeError e);
const char* to_string(Drop d);

using DropCounts = std::array<std::uint64_t, kDropReasons>;

/// The model being served, with everything derived from it once (shared, immutable).
struct ServingModel {
  std::filesystem::path path;
  std::shared_ptr<const Model> model;
  std::shared_ptr<const BasisTable> table;
  EstimatorConfig estimator;
  int steps = 0;                                       ///< forecast steps: horizon * rate
  double dt_s = 0.0;                                   ///< seconds per step: 1 / rate
  Outputs outputs;                                     ///< what a forecast carries, and its steps
  std::unordered_map<std::string, int> channel_index;  ///< name -> model channel
  ReferenceAngles angles;                              ///< sources send file angles; the model's are these
  std::size_t forecast_bytes = 0;                      ///< one forecast's encoding, for a stream id of 64 characters
  /// The skeletons positions are placed on: [0] the model's own (name ""), then
  /// `[skeletons]` by name, each read and checked against the model at load (null, and no
  /// joints, when the model cannot give positions).
  struct NamedSkeleton {
    std::string name;
    std::shared_ptr<const Skeleton> skeleton;
    std::vector<std::string> joints;  ///< of `position` on it
  };
  std::vector<NamedSkeleton> skeletons;
  /// The index into `skeletons` of a frame's `skeleton` (absent: 0, the model's), or -1.
  int skeleton_index(const std::optional<std::string>& name) const;

  /// Load and check a model file (load_model: a regular file of capped size; with
  /// follow_symlink false, not a symbolic link); throws Error (the file named) on any problem.
  static std::shared_ptr<const ServingModel> load(const std::filesystem::path& path, const DaemonConfig& config,
                                                  bool follow_symlink = true);
};

/// The daemon-wide budget of streams, shared by every worker's table: at most
/// streams.max_streams at a time, and new ones at most streams.create_rate_hz on average
/// (a burst of as many as one second's worth), so that a flood of new ids cannot take
/// the memory or the workers' time.
class StreamBudget {
 public:
  explicit StreamBudget(const DaemonConfig& config);
  /// Room for one more stream at `now`; false (and nothing taken) if the daemon is full or
  /// creating too fast. `why` says which.
  bool take(Clock::time_point now, std::string& why);
  /// Streams that have gone (reset, expired, or never kept).
  void give_back(std::size_t n = 1) { used_.fetch_sub(static_cast<std::int64_t>(n), std::memory_order_relaxed); }
  std::int64_t used() const { return used_.load(std::memory_order_relaxed); }

 private:
  const std::int64_t max_;
  const double rate_hz_, burst_;
  std::atomic<std::int64_t> used_{0};
  std::mutex mutex_;  // the token bucket: taken only when a stream is created
  double tokens_;
  Clock::time_point refilled_;
};

/// What handling one message did.
struct Outcome {
  bool published = false;  ///< a forecast was encoded into the output buffer
  Drop reason = Drop::kCount;
  std::string detail;  ///< for the log, when dropped
  std::string stream;  ///< of a drop: the stream id when known (from the topic), for the log
};

class StreamTable {
 public:
  /// `budget`: the daemon's, shared by its tables; none gives the table one of its own.
  StreamTable(std::shared_ptr<const ServingModel> model, const DaemonConfig& config,
              std::shared_ptr<StreamBudget> budget = nullptr);
  ~StreamTable();
  StreamTable(StreamTable&&) noexcept;

  /// Handle one pose message of `parts` ZeroMQ frames (topic, payload). On success the
  /// encoded forecast is in `payload_out` and its topic in `topic_out`.
  Outcome handle(std::string_view topic, std::span<const std::uint8_t> payload, std::size_t parts,
                 Clock::time_point now, std::string& topic_out,
                 std::vector<std::uint8_t>& payload_out);

  /// Which lane a worker queues a frame in, before it is decoded (docs/design.md, "Fair
  /// work"): fast for a small frame of a stream that exists, with fewer than
  /// kFastPerStream of its frames already waiting there; slow for a large one, or any
  /// frame of a stream with frames in the slow lane (its frames keep their order); new for
  /// the frames of a stream that does not exist yet. The worker serves the fast lane
  /// first, then the slow, then the new, and sheds slow and new frames that wait too long:
  /// a stream that was there first never waits behind streams that were not.
  enum class Lane { kFast, kSlow, kNew };
  static constexpr std::size_t kFastPayloadBytes = 16 << 10;  ///< a frame of 1000 named channels is smaller
  static constexpr int kFastPerStream = 4;  ///< a 60 Hz stream has one or two frames waiting at most
  Lane lane_of(std::string_view topic, std::size_t payload_bytes);
  /// A frame queued by lane_of() has been handled or shed: it no longer waits in `lane`.
  void left_lane(std::string_view topic, Lane lane);

  /// A frame on `topic` was shed before it reached this table (`overloaded`, counted in
  /// the totals by the receiver): charge it to the stream, if the stream exists.
  Outcome shed(std::string_view topic);

  /// Forget a stream entirely (docs/protocol.md `reset`); false if it did not exist.
  bool reset(const std::string& stream);
  /// Serve a new model: every stream restarts its estimator on it at its next frame
  /// (counters, and the seq/t ordering, carry on).
  void set_model(std::shared_ptr<const ServingModel> model);
  /// Drop streams idle for longer than the configured timeout; returns how many.
  int expire(Clock::time_point now);

  /// Add this table's streams and counters to `status`.
  void snapshot(Clock::time_point now, proto::DaemonStatus& status) const;

  std::size_t size() const { return streams_.size(); }
  const DropCounts& drops() const { return drops_; }

 private:
  struct Stream;
  Stream* find(std::string_view id);
  /// Count a drop in the totals and charge it to the stream (if any).
  Outcome drop(Drop reason, std::string detail, std::string_view stream, Stream* s);
  /// Charge a drop to the stream only (its dropped count and last error).
  Outcome charge(Drop reason, std::string detail, std::string_view stream, Stream* s);
  /// An angle as the estimator takes it: NaN (unobserved, and counted) beyond kMaxAbsAngleDeg.
  double bounded(double angle_deg) {
    if (std::abs(angle_deg) <= proto::kMaxAbsAngleDeg || std::isnan(angle_deg)) return angle_deg;
    ++out_of_range_;
    return std::numeric_limits<double>::quiet_NaN();
  }
  /// Map the frame's q into model order (by name when it has `channels`; the channels a
  /// named frame leaves out are unobserved); false on a name the model lacks or one given twice.
  bool map_channels(Stream& s, const proto::PoseFrame& frame, std::string& why);
  /// Build and check the stream's mapping for a new `channels` list (once per layout).
  bool map_layout(Stream& s, const std::vector<std::string>& names, std::string& why);
  /// Where the frame stands against the stream's last: in order, stale (a duplicate or a
  /// reordering: dropped), a restarted source (seq and t far back: the stream starts
  /// afresh), or an implausible jump ahead (refused unless kJumpFrames in a row agree).
  enum class Order { kNext, kStale, kRestart, kJump };
  Order order_of(Stream& s, const proto::PoseFrame& f) const;
  /// The stream afresh on a restarted source: a new estimator, its mark forgotten, counted.
  void restart(Stream& s, const proto::PoseFrame& f);
  /// The frame's update and forecast on a stream that exists (`published`: publish() encodes
  /// it next), or the drop that rejects the frame.
  Outcome update(Stream& s, const proto::PoseFrame& f, bool created_now, Clock::time_point now);
  /// The estimator's update on the frame, then the forecast's outputs (forecast.outputs).
  void forecast(Stream& s, const proto::PoseFrame& f);
  /// The stream's latest forecast, encoded into payload_out with its topic.
  void publish(Stream& s, const proto::PoseFrame& f, std::string& topic_out, std::vector<std::uint8_t>& payload_out);

  std::shared_ptr<const ServingModel> model_;
  DaemonConfig config_;
  struct IdHash {  // lets find() look a std::string_view up without building a string
    using is_transparent = void;
    std::size_t operator()(std::string_view id) const { return std::hash<std::string_view>{}(id); }
  };
  std::unordered_map<std::string, std::unique_ptr<Stream>, IdHash, std::equal_to<>> streams_;
  std::shared_ptr<StreamBudget> budget_;
  // Ids without a stream whose frames wait in the slow lane, and how many (lane_of).
  std::unordered_map<std::string, int, IdHash, std::equal_to<>> unborn_;
  proto::PoseDecoder decoder_;  // reused for every frame: decoding allocates nothing
  // With positions published, one per model_->skeletons, per table: their work space is shared.
  std::vector<BodyForecaster> bodies_;
  void make_body();                     // bodies_ for model_
  DropCounts drops_{};
  std::uint64_t frames_in_ = 0, forecasts_out_ = 0, created_ = 0, expired_ = 0, restarts_ = 0, out_of_range_ = 0;
  struct RecentDrop {  // the latest drops, for status (proto::DaemonStatus::recent_drops)
    std::string stream;
    Drop reason = Drop::kCount;
    std::string detail;
    std::chrono::system_clock::time_point at;
  };
  std::array<RecentDrop, proto::DaemonStatus::kRecentDrops> recent_{};
  std::size_t recent_next_ = 0, recent_count_ = 0;
};

}  // namespace phasecast::daemon
