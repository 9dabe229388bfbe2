#include "view_state.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <fmt/format.h>
#include <iterator>
#include <nlohmann/json.hpp>
#include <set>
#include <utility>

namespace phasecast::cli {

using nlohmann::json;

/// A state message's text, written field by field. A state is some 10^4 numbers sixty
/// times a second: built as a JSON tree (nlohmann's) and dumped, its doubles' shortest
/// forms and the tree's allocations were most of the bridge's CPU. Positions go as whole
/// millimetres, what a browser draws, in a third of the text.
class StateText {
 public:
  std::string out;

  StateText& key(std::string_view name) {
    if (out.back() != '{' && out.back() != '[') out += ',';
    out += '"';
    out += name;
    out += "\":";
    return *this;
  }
  StateText& open(char bracket) {
    if (out.back() != '{' && out.back() != '[' && out.back() != ':') out += ',';
    out += bracket;
    return *this;
  }
  StateText& close(char bracket) {
    out += bracket;
    return *this;
  }
  StateText& text(const std::string& s) {  // escaped as JSON (stream ids are the sender's)
    out += json(s).dump(-1, ' ', false, json::error_handler_t::replace);
    return *this;
  }
  StateText& raw(std::string_view s) {
    out += s;
    return *this;
  }
  /// Rounded to the thousandth; a non-finite one as null.
  StateText& milli(double v) {
    if (!std::isfinite(v)) return raw("null");
    fmt::format_to(std::back_inserter(out), "{}", std::round(v * 1000.0) / 1000.0);
    return *this;
  }
  StateText& integer(long long v) {
    const fmt::format_int digits(v);  // no format string to parse: a third of format_to's time
    out.append(digits.data(), digits.size());
    return *this;
  }
  /// `count` values in metres as an array of whole millimetres (non-finite: 0).
  StateText& millimetres(const float* first, std::size_t count) {
    open('[');
    for (std::size_t i = 0; i < count; ++i) {
      if (i) out += ',';
      const float v = first[i];
      integer(std::isfinite(v) ? std::lround(1000.0f * v) : 0L);
    }
    return close(']');
  }
  template <typename T>
  StateText& values(const std::vector<T>& v) {
    open('[');
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (i) out += ',';
      milli(static_cast<double>(v[i]));
    }
    return close(']');
  }
};

namespace {

/// The steps the ghosts are drawn at: up to five, evenly, the horizon last.
std::vector<int> ghost_steps(int n) {
  std::vector<int> steps;
  const int stride = std::max(1, n / 5);
  for (int k = n; k >= 1 && steps.size() < 5; k -= stride) steps.push_back(k);
  std::reverse(steps.begin(), steps.end());
  return steps;
}

/// The root's mean speed over the forecast, m/s (0 without a root path).
double speed_m_s(const proto::ForecastMessage& m) {
  if (m.n < 2 || m.root_position.size() != 3 * static_cast<std::size_t>(m.n)) return 0.0;
  double travelled = 0.0;
  for (int k = 1; k < m.n; ++k) {
    double squared = 0.0;
    for (int a = 0; a < 3; ++a) {
      const double d = m.root_position[3 * k + a] - m.root_position[3 * (k - 1) + a];
      squared += d * d;
    }
    travelled += std::sqrt(squared);
  }
  return travelled / ((m.n - 1) * m.dt);
}

}  // namespace

ViewState::ViewState(ViewSkeleton skeleton, double history_s) : skeleton_(std::move(skeleton)), history_s_(history_s) {}

void ViewState::on_forecast(proto::ForecastMessage m, double wall_s) {
  Stream& s = streams_[m.stream];
  s.score.add(m);
  // The plot's points are about kHistoryStep_s apart, the newest always the latest come
  // due (it moves until the next point is due): every forecast's, 60 a second, would be
  // 18 000 numbers a state at 10 streams, resent at every tick, for a plot 300 px wide.
  if (std::isfinite(s.score.last_model)) {
    const Stream::Due d{wall_s, s.score.last_model, s.score.last_zero};
    const std::size_t n = s.history.size();
    if (n >= 2 && wall_s - s.history[n - 2].wall_s < kHistoryStep_s) {
      s.history.back() = d;
    } else {
      s.history.push_back(d);
      ++s.history_points;
    }
  }
  const auto old = std::find_if(s.history.begin(), s.history.end(),
                                [&](const Stream::Due& d) { return d.wall_s >= wall_s - history_s_; });
  s.history.erase(s.history.begin(), old);
  s.latest = std::move(m);  // kept whole: the next state message reads it
  s.wall_s = wall_s;
  ++version_;
}

void ViewState::on_status(const proto::DaemonStatus& status) {
  std::set<std::string> held;
  for (const auto& s : status.streams) held.insert(s.stream);
  const auto before = streams_.size();
  std::erase_if(streams_, [&](const auto& entry) { return !held.count(entry.first); });
  if (streams_.size() != before) ++version_;
}

std::string ViewState::skeleton_message() const {
  return json{{"type", "skeleton"},
              {"joints", skeleton_.joints},
              {"parents", skeleton_.parents},
              {"up_axis", skeleton_.up_axis}}
      .dump();
}

void ViewState::append_stream(StateText& o, const std::string& id, Stream& s) {
  const proto::ForecastMessage& m = s.latest;
  const auto p3 = 3 * static_cast<std::size_t>(m.p);
  const bool positions = m.p > 0 && m.position.size() == p3 * static_cast<std::size_t>(m.n);
  o.open('{').key("stream").text(id).key("seq").integer(static_cast<long long>(m.seq)).key("t").milli(m.t);
  o.key("status").text(m.status).key("period_s").milli(m.omega > 0.0 ? 2.0 * std::numbers::pi / m.omega : 0.0);
  o.key("speed_m_s").milli(speed_m_s(m)).key("style").values(m.style);
  o.key("error_deg").milli(s.score.last_model).key("zero_velocity_deg").milli(s.score.last_zero);
  o.key("skeleton").text(m.skeleton);
  // Now: the frame's own pose (`position_now`), or from a daemon without it the first step.
  const float* now = m.position_now.size() == p3 ? m.position_now.data() : m.position.data();
  o.key("now_mm").millimetres(now, positions ? p3 : 0);
  o.key("ghosts").open('[');
  if (positions)
    for (const int k : ghost_steps(m.n))
      o.open('{').key("step").integer(k).key("t_s").milli(k * m.dt).key("p_mm")
          .millimetres(&m.position[(k - 1) * p3], p3).close('}');
  o.close(']');
  const bool sd = positions && m.position_std.size() == m.position.size();
  o.key("sd_mm").millimetres(sd ? &m.position_std[(m.n - 1) * p3] : nullptr, sd ? p3 : 0);
  o.key("path_mm").millimetres(m.root_position.data(), m.root_position.size());
  if (s.history_points != s.history_sent) {  // a plot redrawn every 0.1 s, not at every state
    s.history_sent = s.history_points;
    o.key("history").open('[');
    for (const auto& d : s.history)
      o.open('[').milli(s.wall_s - d.wall_s).raw(",").milli(d.error_deg).raw(",").milli(d.zero_velocity_deg).close(']');
    o.close(']');
  }
  o.close('}');
}

std::string ViewState::state_message(std::int64_t built_ms) {
  StateText o;
  o.out.reserve(last_size_ + 256);
  o.raw("{").key("type").raw("\"state\"").key("version").integer(static_cast<long long>(version_));
  o.key("built_ms").integer(built_ms);
  o.key("streams").open('[');
  for (auto& [id, s] : streams_) append_stream(o, id, s);
  o.close(']').close('}');
  last_size_ = o.out.size();
  return std::move(o.out);
}

bool LatestOnly::ready(std::uint64_t version, std::size_t unsent_bytes) {
  if (version <= last_version_) return false;
  if (unsent_bytes > max_unsent_bytes_) {
    ++dropped_;
    return false;
  }
  last_version_ = version;
  ++sent_;
  return true;
}

TickSchedule::Clock::time_point TickSchedule::next(Clock::time_point now) {
  due_ += period_;
  if (due_ + period_ < now) due_ = now;  // more than a period behind: from now on
  return due_;
}

long TickSchedule::wait_ms(Clock::time_point now) const {
  if (due_ <= now) return 0;
  return static_cast<long>(std::chrono::ceil<std::chrono::milliseconds>(due_ - now).count());
}

}  // namespace phasecast::cli
