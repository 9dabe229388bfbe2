/// @file
/// What `phasecast view` shows a browser, from the daemon's forecasts and status: each
/// stream's latest state as one JSON message, and per browser a latest-only sender, so that
/// a slow browser gets the newest state rather than a queue (no sockets here: cmd_view.cpp
/// serves it).
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "phasecast/proto/messages.h"
#include "score.h"

namespace phasecast::cli {

/// The bones the browser draws: the served joints (status `joints`) and each one's parent
/// among them (-1: the body root), with the world's up axis.
struct ViewSkeleton {
  std::vector<std::string> joints;
  std::vector<int> parents;
  int up_axis = 1;  ///< 0 x, 1 y, 2 z
};

class StateText;  // view_state.cpp: a state message's text, written field by field

/// The streams' latest states. Not thread-safe: its owner locks.
class ViewState {
 public:
  static constexpr double kHistoryStep_s = 0.1;  ///< between the error plot's points
  /// `history_s`: how far back the 0.5 s error plot reaches.
  explicit ViewState(ViewSkeleton skeleton, double history_s = 10.0);

  /// A forecast received at wall time `wall_s` (seconds): its stream's state replaced, its
  /// score and error history advanced.
  void on_forecast(proto::ForecastMessage m, double wall_s);
  /// The daemon's status: a stream it no longer holds is dropped from the view.
  void on_status(const proto::DaemonStatus& status);
  /// Bumped by every change: a browser that was sent this version has the latest.
  std::uint64_t version() const { return version_; }
  std::size_t streams() const { return streams_.size(); }

  /// The first message a browser gets: {"type": "skeleton", joints, parents, up_axis}.
  std::string skeleton_message() const;
  /// Every stream's state: {"type": "state", "version", "built_ms", "streams": [...]}:
  /// `built_ms` the wall clock (ms since the epoch) it was built at, which the page draws
  /// it against to measure how far behind it is. Positions in whole millimetres
  /// (docs/protocol.md, "3D forecasts", for the blocks):
  ///   stream, seq, t, status, period_s, speed_m_s, style, error_deg, zero_velocity_deg
  ///   (null until one is due), now_mm (p x 3: `position_now`, else step 1), ghosts ([step, t_s, p_mm (p x 3)]
  ///   at up to five steps, the horizon last), sd_mm (p x 3 at the horizon), path_mm
  ///   (n x 3 root positions), history ([age_s, error, zero velocity] of a forecast come
  ///   due every kHistoryStep_s over the last history_s; only in the first state message
  ///   after it gained a point: a page keeps the last it got).
  std::string state_message(std::int64_t built_ms = 0);

 private:
  struct Stream {
    proto::ForecastMessage latest;
    Score score;
    struct Due {
      double wall_s, error_deg, zero_velocity_deg;
    };
    std::vector<Due> history;  // oldest first, within history_s of the latest
    std::uint64_t history_points = 0;                   // points ever added
    std::uint64_t history_sent = ~std::uint64_t{0};    // history_points at the last message that carried it
    double wall_s = 0.0;
  };
  static void append_stream(StateText& o, const std::string& id, Stream& s);

  ViewSkeleton skeleton_;
  std::size_t last_size_ = 0;  // the last state's length: the next one's reserve
  double history_s_;
  std::map<std::string, Stream> streams_;
  std::uint64_t version_ = 0;
};

/// One browser's sending. At every tick there is at most one message to it: the latest
/// state, when it has not had that version yet and has taken what it was sent before (its
/// connection's unsent bytes within the bound). A newer state that cannot go is one frame
/// dropped; the next tick sends whatever is newest then.
class LatestOnly {
 public:
  explicit LatestOnly(std::size_t max_unsent_bytes = 1 << 20) : max_unsent_bytes_(max_unsent_bytes) {}
  /// Whether to send `version` now, with `unsent_bytes` still queued to this browser;
  /// true marks it sent.
  bool ready(std::uint64_t version, std::size_t unsent_bytes);
  std::uint64_t sent() const { return sent_; }
  std::uint64_t dropped() const { return dropped_; }

 private:
  std::size_t max_unsent_bytes_;
  std::uint64_t last_version_ = 0, sent_ = 0, dropped_ = 0;
};

/// The ticks' schedule: a fixed one, deadline after deadline a period apart, so that neither
/// the timer's latency nor a tick's work stretches the period (re-arming a 17 ms timer after
/// each tick's work gave 57.5 ticks a second, not 60). A tick more than a period late starts
/// the schedule again from `now` instead of firing the missed ones in a burst.
class TickSchedule {
 public:
  using Clock = std::chrono::steady_clock;
  TickSchedule(Clock::duration period, Clock::time_point start) : period_(period), due_(start + period) {}
  /// The deadline of the tick after the one that has just run at `now`.
  Clock::time_point next(Clock::time_point now);
  /// How long from `now` until the deadline, in whole milliseconds rounded up (the timer's unit).
  long wait_ms(Clock::time_point now) const;

 private:
  Clock::duration period_;
  Clock::time_point due_;
};

}  // namespace phasecast::cli
