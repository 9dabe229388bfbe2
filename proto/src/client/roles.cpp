// The three roles of phasecast/client.h: Control, Subscriber (with Forecast) and Source.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "phasecast/client.h"

namespace phasecast::client {

namespace {

std::string ms_text(std::chrono::milliseconds timeout) { return std::to_string(timeout.count()) + " ms"; }

std::size_t index_of(const std::vector<std::string>& names, std::string_view name, const char* kind) {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return i;
  if (names.empty())
    throw std::out_of_range(std::string("no ") + kind + " names yet: they come with the daemon's status (give the "
                            "Subscriber a control endpoint, or wait for the status topic)");
  throw std::out_of_range(std::string(kind) + " '" + std::string(name) + "' is not one of the " +
                          std::to_string(names.size()) + " the daemon serves");
}

void require_name(std::string_view name, const char* what) {
  if (!proto::valid_name(name))
    throw std::invalid_argument(std::string(what) + " '" + std::string(name) + "' is not [A-Za-z0-9_.-]{1,64}");
}

}  // namespace

// ---- Control -------------------------------------------------------------------------

Control::Control(std::string endpoint, std::chrono::milliseconds timeout, Keys keys, zmq::context_t& context)
    : context_(&context),
      endpoint_(endpoint.empty() ? endpoint_of(Role::kControl) : std::move(endpoint)),
      timeout_(timeout),
      keys_(std::move(keys)) {}

proto::ControlReply Control::request(const proto::ControlRequest& request, std::chrono::milliseconds timeout) {
  auto reply = control_request(*context_, endpoint_, request, timeout, keys_);
  if (!reply)
    throw TimeoutError("phasecastd does not answer on " + endpoint_ + " within " + ms_text(timeout) + " (request '" +
                       request.cmd + "')");
  if (!reply->ok) throw ControlError(request.cmd + ": " + reply->error);
  return std::move(*reply);
}

proto::DaemonStatus Control::status() {
  auto reply = request({.cmd = "status"}, timeout_);
  if (!reply.status) throw ProtocolError("status: the reply from " + endpoint_ + " carries no status");
  return std::move(*reply.status);
}

bool Control::reset(const std::string& stream) {
  require_name(stream, "stream id");
  return request({.cmd = "reset", .stream = stream}, timeout_).existed.value_or(false);
}

std::string Control::reload(const std::string& model, bool force, std::chrono::milliseconds timeout) {
  proto::ControlRequest r{.cmd = "reload", .force = force};
  if (!model.empty()) r.model = model;
  return request(r, timeout).model.value_or("");
}

// ---- Forecast ------------------------------------------------------------------------

Forecast::Forecast(proto::ForecastMessage message, std::shared_ptr<const Names> names)
    : message_(std::move(message)), names_(names ? std::move(names) : std::make_shared<const Names>()) {}

std::size_t Forecast::step_index(int step) const {
  if (step < 1 || step > message_.n)
    throw std::out_of_range("step " + std::to_string(step) + " is not one of 1.." + std::to_string(message_.n));
  return static_cast<std::size_t>(step - 1);
}

double Forecast::t_of(int step) const { return message_.t + static_cast<double>(step_index(step) + 1) * message_.dt; }

const std::vector<std::string>& Forecast::channels() const { return names_->channels; }

const std::vector<std::string>& Forecast::joints() const {
  static const std::vector<std::string> none;
  if (message_.skeleton.empty()) return names_->joints;
  const auto it = names_->skeletons.find(message_.skeleton);
  return it == names_->skeletons.end() ? none : it->second;
}

Angle Forecast::channel(int step, std::string_view name) const {
  const std::size_t k = step_index(step);
  if (message_.mean.empty()) throw std::out_of_range("this forecast carries no angles (the daemon's forecast.outputs)");
  const std::size_t c = index_of(channels(), name, "channel");
  if (c >= static_cast<std::size_t>(message_.d))
    throw std::out_of_range("channel '" + std::string(name) + "' is beyond the forecast's d = " + std::to_string(message_.d));
  const std::size_t at = k * static_cast<std::size_t>(message_.d) + c;
  return {message_.mean[at], message_.std.empty() ? 0.0f : message_.std[at]};
}

std::size_t Forecast::joint_index(std::string_view name) const {
  const std::size_t j = index_of(joints(), name, "joint");
  if (j >= static_cast<std::size_t>(message_.p))
    throw std::out_of_range("joint '" + std::string(name) + "' is beyond the forecast's p = " + std::to_string(message_.p));
  return j;
}

Point Forecast::joint_now(std::string_view name) const {
  if (message_.position_now.empty())
    throw std::out_of_range("this forecast carries no position_now (the daemon's forecast.outputs, or an older daemon)");
  const std::size_t at = joint_index(name) * 3;
  Point out;
  for (std::size_t a = 0; a < 3; ++a) out.mean_m[a] = message_.position_now[at + a];
  return out;
}

Point Forecast::joint(int step, std::string_view name) const {
  const std::size_t k = step_index(step);
  if (message_.position.empty())
    throw std::out_of_range("this forecast carries no positions (the daemon's forecast.outputs)");
  const std::size_t at = (k * static_cast<std::size_t>(message_.p) + joint_index(name)) * 3;
  Point out;
  for (std::size_t a = 0; a < 3; ++a) {
    out.mean_m[a] = message_.position[at + a];
    out.std_m[a] = message_.position_std.empty() ? 0.0f : message_.position_std[at + a];
  }
  return out;
}

Point Forecast::root(int step) const {
  const std::size_t k = step_index(step);
  if (message_.root_position.empty())
    throw std::out_of_range("this forecast carries no root (its frames sent none, or the daemon's forecast.outputs)");
  Point out;
  for (std::size_t a = 0; a < 3; ++a) {
    out.mean_m[a] = message_.root_position[k * 3 + a];
    out.std_m[a] = message_.root_position_std.empty() ? 0.0f : message_.root_position_std[k * 3 + a];
  }
  return out;
}

// ---- Subscriber ----------------------------------------------------------------------

namespace {

/// The status topic and the streams' topics; the exact ones wanted (ZeroMQ's are prefixes:
/// "walker" would match "walker2"), empty for all.
std::vector<std::string> topics_of(const std::vector<std::string>& streams) {
  std::vector<std::string> wanted;
  for (const auto& s : streams) {
    require_name(s, "stream id");
    wanted.push_back(proto::forecast_topic(s));
  }
  return wanted;
}

std::vector<std::string> prefixes_of(const std::vector<std::string>& wanted) {
  std::vector<std::string> prefixes{std::string(proto::kStatusTopic)};
  if (wanted.empty()) prefixes.push_back(proto::forecast_topic(""));
  prefixes.insert(prefixes.end(), wanted.begin(), wanted.end());
  return prefixes;
}

}  // namespace

Subscriber::Subscriber(SubscriberOptions options, zmq::context_t& context)
    : wanted_(topics_of(options.streams)),
      socket_(connect_subscriber(context,
                                 options.endpoint.empty() ? endpoint_of(Role::kForecast) : options.endpoint,
                                 prefixes_of(wanted_), options.keys)),
      names_(std::make_shared<const Names>()) {
  if (options.control == "-") return;
  try {  // the names now, when a control endpoint answers; else the status topic's, within a second
    Control control(options.control, options.names_timeout, options.keys, context);
    take_status(control.status());
  } catch (const TimeoutError&) {
  } catch (const ControlError&) {
  }
}

void Subscriber::take_status(proto::DaemonStatus status) {
  const bool same = names_->channels == status.channels && names_->joints == status.joints &&
                    names_->skeletons == status.skeletons;
  if (!same)  // a new Names, so that the forecasts already out keep theirs
    names_ = std::make_shared<const Names>(Names{status.channels, status.joints, status.skeletons});
  status_ = std::move(status);
}

std::optional<Forecast> Subscriber::forecast_of(std::string_view topic, std::span<const std::uint8_t> payload) {
  if (topic == proto::kStatusTopic) {
    auto decoded = proto::decode_status(payload);
    if (auto* rej = std::get_if<proto::Rejection>(&decoded)) throw ProtocolError("status: " + rej->detail);
    take_status(std::move(std::get<proto::DaemonStatus>(decoded)));
    return std::nullopt;
  }
  if (!wanted_.empty() && std::find(wanted_.begin(), wanted_.end(), topic) == wanted_.end()) return std::nullopt;
  auto decoded = proto::decode_forecast(topic, payload);
  if (auto* rej = std::get_if<proto::Rejection>(&decoded))
    throw ProtocolError("forecast on '" + std::string(topic) + "': " + rej->detail);
  return Forecast(std::move(std::get<proto::ForecastMessage>(decoded)), names_);
}

std::optional<Forecast> Subscriber::next(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (!wait_readable(socket_, std::max(left, std::chrono::milliseconds(0)))) return std::nullopt;
    auto parts = receive_multipart(socket_);
    if (parts.size() == 2) {
      const std::string_view topic(static_cast<const char*>(parts[0].data()), parts[0].size());
      auto f = forecast_of(topic, {static_cast<const std::uint8_t*>(parts[1].data()), parts[1].size()});
      if (f) return f;
    }
    if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
  }
}

// ---- Source --------------------------------------------------------------------------

namespace {

/// The frame every send fills in: the source's stream, channel names and skeleton, checked.
proto::PoseFrame first_frame(std::string stream, SourceOptions& options) {
  require_name(stream, "stream id");
  if (!options.skeleton.empty()) require_name(options.skeleton, "skeleton");
  proto::PoseFrame frame;
  frame.stream = std::move(stream);
  if (!options.channels.empty()) frame.channels = std::move(options.channels);
  if (!options.skeleton.empty()) frame.skeleton = std::move(options.skeleton);
  return frame;
}

}  // namespace

Source::Source(std::string stream, SourceOptions options, zmq::context_t& context)
    : frame_(first_frame(std::move(stream), options)),
      socket_(connect_pose_publisher(context, options.endpoint.empty() ? endpoint_of(Role::kPose) : options.endpoint,
                                     options.connect_timeout, options.keys)),
      start_(std::chrono::steady_clock::now()) {}

std::uint64_t Source::send(std::span<const double> q_deg, std::optional<double> t_s,
                           const std::optional<proto::RootWire>& root) {
  if (frame_.channels && frame_.channels->size() != q_deg.size())
    throw std::invalid_argument(std::to_string(q_deg.size()) + " values for the source's " +
                                std::to_string(frame_.channels->size()) + " channel names");
  frame_.q.assign(q_deg.begin(), q_deg.end());
  return send_frame(t_s, root);
}

std::uint64_t Source::send(const std::map<std::string, double>& q_deg_by_channel, std::optional<double> t_s,
                           const std::optional<proto::RootWire>& root) {
  std::vector<std::string> names;
  frame_.q.clear();
  for (const auto& [name, value] : q_deg_by_channel) {
    names.push_back(name);
    frame_.q.push_back(value);
  }
  auto kept = std::exchange(frame_.channels, std::move(names));
  try {
    const auto seq = send_frame(t_s, root);
    frame_.channels = std::move(kept);
    return seq;
  } catch (...) {
    frame_.channels = std::move(kept);
    throw;
  }
}

std::uint64_t Source::send_frame(std::optional<double> t_s, const std::optional<proto::RootWire>& root) {
  const double t = t_s ? *t_s : std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (!std::isfinite(t) || (last_t_s_ && !(t > *last_t_s_)))
    throw std::invalid_argument("t = " + std::to_string(t) + " s does not increase on the last frame's " +
                                std::to_string(last_t_s_.value_or(0.0)) + " s");
  for (std::size_t i = 0; i < frame_.q.size(); ++i)
    if (std::isinf(frame_.q[i]))
      throw std::invalid_argument("angle " + std::to_string(i) + " is infinite (NaN says unobserved)");
  if (root)
    if (auto why = proto::check_root(*root)) throw std::invalid_argument(why->detail);
  frame_.t = t;
  frame_.root = root;
  send_pose(socket_, frame_);
  last_t_s_ = t;
  return frame_.seq++;
}

}  // namespace phasecast::client
