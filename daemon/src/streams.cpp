#include "streams.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "phasecast/bvh.h"
#include "phasecast/error.h"

namespace phasecast::daemon {

Drop drop_of(proto::DecodeError e) {
  switch (e) {
    case proto::DecodeError::kOversized:
      return Drop::kOversized;
    case proto::DecodeError::kWrongFrameCount:
      return Drop::kWrongFrameCount;
    case proto::DecodeError::kNotMsgpack:
      return Drop::kNotMsgpack;
    case proto::DecodeError::kTruncated:
      return Drop::kTruncated;
    case proto::DecodeError::kNotAMap:
      return Drop::kNotAMap;
    case proto::DecodeError::kMissingKey:
      return Drop::kMissingKey;
    case proto::DecodeError::kWrongType:
      return Drop::kWrongType;
    case proto::DecodeError::kUnknownVersion:
      return Drop::kUnknownVersion;
    case proto::DecodeError::kInvalidStream:
      return Drop::kInvalidStream;
    case proto::DecodeError::kTopicMismatch:
      return Drop::kTopicMismatch;
    case proto::DecodeError::kNonFinite:
      return Drop::kNonFinite;
    case proto::DecodeError::kBadValue:
      return Drop::kBadValue;
  }
  return Drop::kInternal;  // an enumerator added to the codec but not here (-Wswitch warns)
}

const char* to_string(Drop d) {
  switch (d) {
    case Drop::kOversized:
      return proto::to_string(proto::DecodeError::kOversized);
    case Drop::kWrongFrameCount:
      return proto::to_string(proto::DecodeError::kWrongFrameCount);
    case Drop::kNotMsgpack:
      return proto::to_string(proto::DecodeError::kNotMsgpack);
    case Drop::kTruncated:
      return proto::to_string(proto::DecodeError::kTruncated);
    case Drop::kNotAMap:
      return proto::to_string(proto::DecodeError::kNotAMap);
    case Drop::kMissingKey:
      return proto::to_string(proto::DecodeError::kMissingKey);
    case Drop::kWrongType:
      return proto::to_string(proto::DecodeError::kWrongType);
    case Drop::kUnknownVersion:
      return proto::to_string(proto::DecodeError::kUnknownVersion);
    case Drop::kInvalidStream:
      return proto::to_string(proto::DecodeError::kInvalidStream);
    case Drop::kTopicMismatch:
      return proto::to_string(proto::DecodeError::kTopicMismatch);
    case Drop::kNonFinite:
      return proto::to_string(proto::DecodeError::kNonFinite);
    case Drop::kBadValue:
      return proto::to_string(proto::DecodeError::kBadValue);
    case Drop::kWrongChannelCount:
      return "wrong_channel_count";
    case Drop::kChannelMismatch:
      return "channel_mismatch";
    case Drop::kSeqNotIncreasing:
      return "seq_not_increasing";
    case Drop::kTimeNotIncreasing:
      return "t_not_increasing";
    case Drop::kTooManyStreams:
      return "too_many_streams";
    case Drop::kImplausibleJump:
      return "implausible_jump";
    case Drop::kUnknownSkeleton:
      return "unknown_skeleton";
    case Drop::kOverloaded:
      return "overloaded";
    case Drop::kInternal:
      return "internal_error";
    case Drop::kCount:
      break;
  }
  return "unknown";
}

namespace {

/// ServingModel::skeletons: the model's, then each of [skeletons] read and placed once
/// (BodyForecaster checks its channels and axes against the model's).
std::vector<ServingModel::NamedSkeleton> load_skeletons(const DaemonConfig& config, const Model& model) {
  const bool placeable = BodyForecaster::unavailable_because(model).empty();
  std::vector<ServingModel::NamedSkeleton> out;
  out.push_back({"", placeable ? model.skeleton : nullptr, {}});
  if (placeable) out.back().joints = BodyForecaster(model).joint_names();
  for (const auto& [name, file] : config.skeletons) {
    out.push_back({name, nullptr, {}});
    if (!placeable) continue;
    try {
      out.back().skeleton = std::make_shared<const Skeleton>(load_skeleton(file.path, BvhUnits{file.bvh_unit_m}));
      out.back().joints = BodyForecaster(model, out.back().skeleton).joint_names();
    } catch (const std::exception& e) {
      throw Error(fmt::format("skeletons.{}: {}", name, e.what()));
    }
  }
  return out;
}

}  // namespace

int ServingModel::skeleton_index(const std::optional<std::string>& name) const {
  if (!name) return 0;
  for (std::size_t i = 1; i < skeletons.size(); ++i)
    if (skeletons[i].name == *name) return static_cast<int>(i);
  return -1;
}

std::shared_ptr<const ServingModel> ServingModel::load(const std::filesystem::path& path,
                                                       const DaemonConfig& config, bool follow_symlink) {
  auto m = std::make_shared<ServingModel>();
  m->path = path;
  m->model = std::make_shared<const Model>(load_model(path, follow_symlink));
  m->table = std::make_shared<const BasisTable>(*m->model);
  m->estimator = config.estimator();
  m->dt_s = 1.0 / m->model->rate_hz;
  m->steps = static_cast<int>(std::lround(config.horizon_s * m->model->rate_hz));
  if (m->steps < 1)
    throw Error(fmt::format("{}: a horizon of {} s is less than one frame at {} Hz", path.string(),
                            config.horizon_s, m->model->rate_hz));
  for (int d = 0; d < m->model->channel_count(); ++d)
    m->channel_index.emplace(m->model->channels[d], d);
  m->angles = reference_angles_of(*m->model);
  m->outputs = Outputs::resolve(config, *m->model, m->steps, m->dt_s, path.string());
  m->skeletons = load_skeletons(config, *m->model);
  std::size_t joints = 0;
  for (const auto& sk : m->skeletons) joints = std::max(joints, sk.joints.size());
  m->forecast_bytes = m->outputs.largest_forecast_bytes(m->model->channel_count(), m->model->style_count(), joints);
  return m;
}

namespace {

/// Why a frame's `skeleton` is refused: the names it could have given.
std::string unknown_skeleton(const ServingModel& m, const std::string& name) {
  std::string known;
  for (std::size_t i = 1; i < m.skeletons.size(); ++i) known += (known.empty() ? "" : ", ") + m.skeletons[i].name;
  return fmt::format("skeleton '{}' is not one of the daemon's ({})", name,
                     known.empty() ? "it has none: see [skeletons] in its configuration" : known);
}

// The order of a stream's frames (docs/protocol.md, "Order and restarts").
constexpr double kRestartBackS = 1.0;         ///< t this far back (and seq back) is a restarted source
constexpr double kMaxForwardS = 3600.0;       ///< t further ahead than this of the last is implausible...
constexpr std::uint64_t kMaxSeqStep = 1u << 24;  ///< ...and so is a seq step beyond this (39 h at 120 Hz)
constexpr std::uint64_t kMaxReorderFrames = 120;  ///< a seq further back than this is not a late frame
constexpr int kJumpFrames = 3;                ///< frames in a row, in order among themselves, that confirm a jump

}  // namespace

StreamBudget::StreamBudget(const DaemonConfig& config)
    : max_(config.max_streams),
      rate_hz_(config.create_rate_hz),
      burst_(config.create_rate_hz),
      tokens_(config.create_rate_hz),
      refilled_(Clock::now()) {}

bool StreamBudget::take(Clock::time_point now, std::string& why) {
  if (used_.fetch_add(1, std::memory_order_relaxed) >= max_) {
    used_.fetch_sub(1, std::memory_order_relaxed);
    why = fmt::format("{} streams already (streams.max_streams)", max_);
    return false;
  }
  std::lock_guard lock(mutex_);
  tokens_ = std::min(burst_, tokens_ + rate_hz_ * std::chrono::duration<double>(now - refilled_).count());
  refilled_ = std::max(refilled_, now);
  if (tokens_ < 1.0) {
    used_.fetch_sub(1, std::memory_order_relaxed);
    why = fmt::format("new streams come faster than {:g} per second (streams.create_rate_hz)", rate_hz_);
    return false;
  }
  tokens_ -= 1.0;
  return true;
}

struct StreamTable::Stream {
  Stream(const ServingModel& m, std::string stream_id)
      : id(std::move(stream_id)),
        estimator(m.model, m.table, m.estimator),
        q(m.model->channel_count()),
        ever_sent(static_cast<std::size_t>(m.model->channel_count()), 0) {}

  std::string id;
  Estimator estimator;
  Eigen::VectorXd q;  // D, model order, degrees
  Forecast forecast;
  BodyBuffers body;   // the root and joint forecasts (forecast.outputs)
  int skeleton = 0;   // the latest frame's, into ServingModel::skeletons
  RootPose root;      // the frame's, when it has one
  bool has_last = false;
  std::uint64_t last_seq = 0;
  double last_t = 0.0;
  std::uint64_t frames = 0, forecasts = 0, dropped = 0, restarts = 0;
  int waiting_fast = 0, waiting_slow = 0;  // its frames queued in a worker's lanes (lane_of)
  int jump_run = 0;                   // frames in a row refused as an implausible jump...
  std::uint64_t jump_seq = 0;         // ...and the last of them, which the next must follow
  double jump_t = 0.0;
  Clock::time_point last_seen;
  std::vector<std::string> channel_names;  // the last `channels` list seen, and its mapping:
  std::vector<int> channel_map;            // incoming position -> model channel
  std::vector<int> unnamed;                // model channels the layout leaves out: NaN each frame
  std::vector<char> ever_sent;             // D: named (or sent by position) in some frame
  std::string error;                       // last per-stream error, for status
};

StreamTable::StreamTable(std::shared_ptr<const ServingModel> model, const DaemonConfig& config,
                         std::shared_ptr<StreamBudget> budget)
    : model_(std::move(model)),
      config_(config),
      budget_(budget ? std::move(budget) : std::make_shared<StreamBudget>(config)) {
  make_body();
}

void StreamTable::make_body() {
  const Outputs& o = model_->outputs;
  bodies_.clear();
  if (o.positions || o.positions_std)
    for (const auto& s : model_->skeletons) bodies_.emplace_back(*model_->model, s.skeleton);
}
StreamTable::~StreamTable() {
  if (budget_) budget_->give_back(streams_.size());  // a moved-from table has none
}
StreamTable::StreamTable(StreamTable&&) noexcept = default;

StreamTable::Stream* StreamTable::find(std::string_view id) {
  auto it = streams_.find(id);
  return it == streams_.end() ? nullptr : it->second.get();
}

Outcome StreamTable::drop(Drop reason, std::string detail, std::string_view stream, Stream* s) {
  ++drops_[static_cast<int>(reason)];
  RecentDrop& recent = recent_[recent_next_];
  recent_next_ = (recent_next_ + 1) % recent_.size();
  recent_count_ = std::min(recent_count_ + 1, recent_.size());
  recent.stream.assign(stream);
  recent.reason = reason;
  recent.detail = detail;
  recent.at = std::chrono::system_clock::now();
  return charge(reason, std::move(detail), stream, s);
}

Outcome StreamTable::charge(Drop reason, std::string detail, std::string_view stream, Stream* s) {
  if (s) {
    ++s->dropped;
    s->error = fmt::format("{}: {}", to_string(reason), detail);
  }
  return Outcome{false, reason, std::move(detail), std::string(stream)};
}

StreamTable::Lane StreamTable::lane_of(std::string_view topic, std::size_t payload_bytes) {
  const std::string_view id = proto::pose_topic_stream(topic);
  Stream* s = find(id);
  // A stream that does not exist yet, or whose first frames still wait to create it: its
  // frames queue behind those, in order.
  if (auto it = unborn_.find(id); !s || it != unborn_.end()) {
    if (it == unborn_.end()) it = unborn_.emplace(std::string(id), 0).first;
    ++it->second;
    return Lane::kNew;
  }
  const bool fast = payload_bytes <= kFastPayloadBytes && s->waiting_slow == 0 && s->waiting_fast < kFastPerStream;
  ++(fast ? s->waiting_fast : s->waiting_slow);
  return fast ? Lane::kFast : Lane::kSlow;
}

void StreamTable::left_lane(std::string_view topic, Lane lane) {
  const std::string_view id = proto::pose_topic_stream(topic);
  if (lane == Lane::kNew) {
    if (auto it = unborn_.find(id); it != unborn_.end() && --it->second <= 0) unborn_.erase(it);
    return;
  }
  Stream* s = find(id);
  if (!s) return;  // reset or expired meanwhile
  int& waiting = lane == Lane::kFast ? s->waiting_fast : s->waiting_slow;
  waiting = std::max(0, waiting - 1);
}

Outcome StreamTable::shed(std::string_view topic) {
  // The totals are the receiver's: only the stream's own count here.
  const std::string_view id = proto::pose_topic_stream(topic);
  return charge(Drop::kOverloaded, "a worker's queue was full: the frame was shed unread", id,
                find(id));
}

bool StreamTable::map_channels(Stream& s, const proto::PoseFrame& f, std::string& why) {
  const int D = model_->model->channel_count();
  if (!f.channels) {
    if (static_cast<int>(f.q.size()) != D) {
      why = fmt::format("q has {} values, the model has {} channels", f.q.size(), D);
      return false;
    }
    for (int d = 0; d < D; ++d) s.q[d] = bounded(f.q[d]);
    std::fill(s.ever_sent.begin(), s.ever_sent.end(), 1);
  } else {
    if (*f.channels != s.channel_names && !map_layout(s, *f.channels, why)) return false;
    for (int d : s.unnamed) s.q[d] = std::numeric_limits<double>::quiet_NaN();  // unobserved
    for (std::size_t i = 0; i < s.channel_map.size(); ++i) s.q[s.channel_map[i]] = bounded(f.q[i]);
  }
  model_->angles.from_file(s.q);  // a BVH model's angles are from each joint's reference
  return true;
}

bool StreamTable::map_layout(Stream& s, const std::vector<std::string>& names, std::string& why) {
  const int D = model_->model->channel_count();
  std::vector<int> map(names.size(), -1);
  std::vector<char> named(static_cast<std::size_t>(D), 0);
  for (std::size_t i = 0; i < map.size(); ++i) {
    const auto it = model_->channel_index.find(names[i]);
    if (it == model_->channel_index.end()) {
      why = fmt::format("channel '{}' is not one of the model's", names[i]);
      return false;
    }
    if (named[static_cast<std::size_t>(it->second)]) {
      why = fmt::format("channel '{}' appears twice", names[i]);
      return false;
    }
    named[static_cast<std::size_t>(it->second)] = 1;
    map[i] = it->second;
  }
  if (map.empty()) {
    why = "the frame names no channel";
    return false;
  }
  // A source that tracks only some of the model's channels (no fingers, no toes): the rest
  // are unobserved, as NaN would say.
  s.unnamed.clear();
  for (int d = 0; d < D; ++d) {
    if (named[static_cast<std::size_t>(d)]) s.ever_sent[static_cast<std::size_t>(d)] = 1;
    else s.unnamed.push_back(d);
  }
  s.channel_names = names;
  s.channel_map = std::move(map);
  return true;
}

Outcome StreamTable::handle(std::string_view topic, std::span<const std::uint8_t> payload,
                            std::size_t parts, Clock::time_point now, std::string& topic_out,
                            std::vector<std::uint8_t>& payload_out) {
  ++frames_in_;
  const std::string_view topic_id = proto::pose_topic_stream(topic);
  Stream* s = find(topic_id);  // for per-stream counting of bad messages; never created by one
  if (parts != 2)
    return drop(Drop::kWrongFrameCount,
                fmt::format("message of {} ZeroMQ frames (expected topic, payload)", parts),
                topic_id, s);
  if (payload.size() > config_.max_payload_bytes)
    return drop(Drop::kOversized,
                fmt::format("payload of {} bytes exceeds the limit of {}", payload.size(),
                            config_.max_payload_bytes),
                topic_id, s);
  if (auto rejected = decoder_.decode(topic, payload, config_.max_payload_bytes))
    return drop(drop_of(rejected->reason), std::move(rejected->detail), topic_id, s);
  const proto::PoseFrame& f = decoder_.frame();

  const bool created_now = !s;
  if (created_now) {
    if (std::string why; !budget_->take(now, why)) return drop(Drop::kTooManyStreams, std::move(why), f.stream, nullptr);
    auto fresh = std::make_unique<Stream>(*model_, f.stream);
    s = fresh.get();
    s->last_seen = now;
    // Only a frame that passes every check of update() keeps the stream.
    streams_.emplace(f.stream, std::move(fresh));
    ++created_;
  }
  Outcome o = update(*s, f, created_now, now);
  if (o.published) publish(*s, f, topic_out, payload_out);
  return o;
}

Outcome StreamTable::update(Stream& s, const proto::PoseFrame& f, bool created_now, Clock::time_point now) {
  auto reject = [&](Drop reason, std::string why) {
    Outcome o = drop(reason, std::move(why), f.stream, &s);
    if (created_now) {  // a stream is only created by a good frame
      streams_.erase(f.stream);
      budget_->give_back();
      --created_;
    }
    return o;
  };
  switch (order_of(s, f)) {
    case Order::kNext:
      break;
    case Order::kStale:
      if (f.seq <= s.last_seq) return reject(Drop::kSeqNotIncreasing, fmt::format("seq {} after {}", f.seq, s.last_seq));
      return reject(Drop::kTimeNotIncreasing, fmt::format("t {:.6f} s after {:.6f} s", f.t, s.last_t));
    case Order::kJump:
      return reject(Drop::kImplausibleJump,
                    fmt::format("seq {} at t {:.6g} s is far from seq {} at t {:.6f} s (refused; {} such frames in "
                                "order restart the stream)",
                                f.seq, f.t, s.last_seq, s.last_t, kJumpFrames));
    case Order::kRestart:
      restart(s, f);
      break;
  }
  std::string why;
  if (!map_channels(s, f, why))
    return reject(f.channels ? Drop::kChannelMismatch : Drop::kWrongChannelCount, std::move(why));
  const int skeleton = model_->skeleton_index(f.skeleton);
  if (skeleton < 0) return reject(Drop::kUnknownSkeleton, unknown_skeleton(*model_, *f.skeleton));
  s.skeleton = skeleton;
  try {
    forecast(s, f);
  } catch (const std::exception& e) {
    // Not reachable by any input we know of (the checks above cover the estimator's);
    // if it happens, the stream starts over rather than carry a half-updated state.
    s.estimator.reset();
    return reject(Drop::kInternal, fmt::format("estimator failed: {}", e.what()));
  }
  s.has_last = true;
  s.last_seq = f.seq;
  s.last_t = f.t;
  s.jump_run = 0;
  s.last_seen = now;
  ++s.frames;
  s.error.clear();
  return Outcome{true, Drop::kCount, {}, {}};
}

void StreamTable::forecast(Stream& s, const proto::PoseFrame& f) {
  if (f.root) {  // the wire's quaternion is x, y, z, w; Eigen's constructor takes w first
    const auto& q = f.root->quat_xyzw;
    s.root.position_m = Eigen::Vector3d(f.root->position_m[0], f.root->position_m[1], f.root->position_m[2]);
    s.root.orientation = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).toRotationMatrix();
  }
  s.estimator.update(f.t, s.q, f.root ? &s.root : nullptr);
  const Outputs& o = model_->outputs;
  s.estimator.forecast(o.steps, o.dt_s, s.forecast);
  if (!o.any_3d()) return;
  s.estimator.forecast_root(o.steps, o.dt_s, s.body.root);
  s.body.copy_root(static_cast<int>(model_->model->root_motion->frame.up));
  if (bodies_.empty()) return;
  BodyForecaster& body = bodies_[static_cast<std::size_t>(s.skeleton)];
  if (!o.positions) return body.forecast(s.forecast, s.body.root, s.body.body);
  // Now (`position_now`): a channel the source leaves out is placed where the filter has it
  // next, not at rest; the body root at the frame's own pose, else at the root's step 0.
  NowFrame& now = s.body.now;
  now.angles_deg = s.q.cast<float>().array().isNaN().select(s.forecast.mean.col(0).array(), s.q.cast<float>().array());
  now.pose = f.root ? s.root : body.pose_now(s.body.root);
  body.forecast(s.forecast, s.body.root, s.body.body, &now);
}

StreamTable::Order StreamTable::order_of(Stream& s, const proto::PoseFrame& f) const {
  if (!s.has_last) return Order::kNext;
  const bool ahead = f.seq > s.last_seq && f.t > s.last_t;
  if (ahead && f.t - s.last_t <= kMaxForwardS && f.seq - s.last_seq <= kMaxSeqStep) return Order::kNext;
  const bool t_far_back = f.t < s.last_t - kRestartBackS;
  if (t_far_back && f.seq < s.last_seq) return Order::kRestart;  // both back: a restarted source
  const bool seq_far_back = f.seq < s.last_seq && s.last_seq - f.seq > kMaxReorderFrames;
  if (!ahead && !t_far_back && !seq_far_back) return Order::kStale;  // a duplicate or a small reordering
  // Far off the mark in one of the two, or far ahead in both: one such frame (t = 1e300,
  // seq = 2^64 - 1) must not become the mark every later frame is refused against. Several
  // in order among themselves are a source whose clock or counter really moved (or was
  // reset alone): the stream restarts on them.
  const bool follows = s.jump_run > 0 && f.seq > s.jump_seq && f.t > s.jump_t && f.t - s.jump_t <= kRestartBackS;
  s.jump_run = follows ? s.jump_run + 1 : 1;
  s.jump_seq = f.seq;
  s.jump_t = f.t;
  return s.jump_run >= kJumpFrames ? Order::kRestart : Order::kJump;
}

void StreamTable::restart(Stream& s, const proto::PoseFrame& f) {
  spdlog::info("stream '{}': its source restarted (seq {} at t {:.3f} s after seq {} at t {:.3f} s); it starts afresh",
               s.id, f.seq, f.t, s.last_seq, s.last_t);
  s.estimator.reset();
  s.has_last = false;
  s.jump_run = 0;
  ++s.restarts;
  ++restarts_;
}

void StreamTable::publish(Stream& s, const proto::PoseFrame& f, std::string& topic_out,
                          std::vector<std::uint8_t>& payload_out) {
  const Forecast& fc = s.forecast;
  const Outputs& o = model_->outputs;
  const auto cells = o.angles ? static_cast<std::size_t>(fc.mean.size()) : std::size_t{0};
  const Eigen::VectorXd& w = s.estimator.style();
  proto::ForecastView view{s.id, f.seq, f.t, o.dt_s, static_cast<int>(fc.mean.cols()),
                           o.angles ? static_cast<int>(fc.mean.rows()) : 0, std::span<const float>(fc.mean.data(), cells),
                           std::span<const float>(fc.std.data(), cells), s.estimator.phase(), s.estimator.omega(),
                           std::span<const double>(w.data(), static_cast<std::size_t>(w.size())),
                           to_string(s.estimator.status()),
                           std::span<const double>(s.q.data(), o.angles ? static_cast<std::size_t>(s.q.size()) : 0),
                           {}, {}, {}, {}, 0, {}, {}, {}};
  add_3d(o, s.body, view);
  if (s.skeleton > 0) view.skeleton = model_->skeletons[static_cast<std::size_t>(s.skeleton)].name;
  proto::encode_forecast(view, payload_out);
  topic_out.assign("forecast/").append(s.id);
  ++s.forecasts;
  ++forecasts_out_;
}

bool StreamTable::reset(const std::string& stream) {
  unborn_.erase(stream);  // its queued frames are gone with it (the worker's reset)
  if (streams_.erase(stream) == 0) return false;
  budget_->give_back();
  return true;
}

void StreamTable::set_model(std::shared_ptr<const ServingModel> model) {
  model_ = std::move(model);
  make_body();
  for (auto& [id, s] : streams_) {
    auto fresh = std::make_unique<Stream>(*model_, id);
    fresh->has_last = s->has_last;
    fresh->last_seq = s->last_seq;
    fresh->last_t = s->last_t;
    fresh->frames = s->frames;
    fresh->forecasts = s->forecasts;
    fresh->dropped = s->dropped;
    fresh->restarts = s->restarts;
    fresh->waiting_fast = s->waiting_fast;
    fresh->waiting_slow = s->waiting_slow;
    fresh->last_seen = s->last_seen;
    s = std::move(fresh);
  }
}

int StreamTable::expire(Clock::time_point now) {
  const auto limit = std::chrono::duration<double>(config_.idle_timeout_s);
  int n = 0;
  for (auto it = streams_.begin(); it != streams_.end();) {
    if (now - it->second->last_seen > limit) {
      it = streams_.erase(it);
      ++n;
    } else {
      ++it;
    }
  }
  expired_ += static_cast<std::uint64_t>(n);
  budget_->give_back(static_cast<std::size_t>(n));
  return n;
}

void StreamTable::snapshot(Clock::time_point now, proto::DaemonStatus& status) const {
  status.frames_in += frames_in_;
  status.forecasts_out += forecasts_out_;
  status.streams_created += created_;
  status.streams_expired += expired_;
  status.restarts += restarts_;
  status.values_out_of_range += out_of_range_;
  for (int r = 0; r < kDropReasons; ++r)
    if (drops_[r]) status.dropped[to_string(static_cast<Drop>(r))] += drops_[r];
  for (const auto& [id, s] : streams_) {
    proto::StreamStatus st;
    st.stream = id;
    st.frames = s->frames;
    st.forecasts = s->forecasts;
    st.dropped = s->dropped;
    st.last_seq = s->last_seq;
    st.last_t = s->last_t;
    st.idle_s = std::chrono::duration<double>(now - s->last_seen).count();
    st.status = to_string(s->estimator.status());
    st.phase = s->estimator.phase();
    st.omega = s->estimator.omega();
    st.error = s->error;
    st.restarts = s->restarts;
    for (std::size_t d = 0; d < s->ever_sent.size(); ++d)
      if (!s->ever_sent[d]) st.channels_never_sent.push_back(model_->model->channels[d]);
    status.streams.push_back(std::move(st));
  }
  const auto wall = std::chrono::system_clock::now();
  for (std::size_t k = 0; k < recent_count_; ++k) {  // newest first
    const RecentDrop& d = recent_[(recent_next_ + recent_.size() - 1 - k) % recent_.size()];
    status.recent_drops.push_back(
        {d.stream, to_string(d.reason), d.detail, std::chrono::duration<double>(wall - d.at).count()});
  }
}

}  // namespace phasecast::daemon
