// The pose and forecast messages, their topics and the decode errors (docs/protocol.md).
#include <cmath>
#include <memory>
#include <tuple>

#include "codec.h"

namespace phasecast::proto {

using namespace codec;

const char* to_string(DecodeError e) {
  switch (e) {
    case DecodeError::kOversized:
      return "oversized";
    case DecodeError::kWrongFrameCount:
      return "wrong_frame_count";
    case DecodeError::kNotMsgpack:
      return "not_msgpack";
    case DecodeError::kTruncated:
      return "truncated";
    case DecodeError::kNotAMap:
      return "not_a_map";
    case DecodeError::kMissingKey:
      return "missing_key";
    case DecodeError::kWrongType:
      return "wrong_type";
    case DecodeError::kUnknownVersion:
      return "unknown_version";
    case DecodeError::kInvalidStream:
      return "invalid_stream";
    case DecodeError::kTopicMismatch:
      return "topic_mismatch";
    case DecodeError::kNonFinite:
      return "non_finite";
    case DecodeError::kBadValue:
      return "bad_value";
  }
  return "unknown";
}

bool valid_name(std::string_view id) {
  if (id.empty() || id.size() > 64) return false;
  for (char c : id)
    if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
          c == '.' || c == '-'))
      return false;
  return true;
}

std::string pose_topic(std::string_view stream) { return "pose/" + std::string(stream); }

std::string_view pose_topic_stream(std::string_view topic) {
  constexpr std::string_view kPrefix = "pose/";
  return topic.starts_with(kPrefix) ? topic.substr(kPrefix.size()) : std::string_view{};
}
std::string forecast_topic(std::string_view stream) { return "forecast/" + std::string(stream); }

namespace {

/// `n` numbers of the array `o` into `out`, or why not.
std::optional<Rejection> fixed_numbers(const msgpack::object* o, const char* key, double* out, std::size_t n) {
  if (!o || o->type != msgpack::type::ARRAY || o->via.array.size != n)
    return reject(DecodeError::kWrongType, std::string("'root.") + key + "' must be an array of " + std::to_string(n) + " numbers");
  for (std::size_t i = 0; i < n; ++i)
    if (!as_number(o->via.array.ptr[i], out[i]) || !std::isfinite(out[i]))
      return reject(DecodeError::kNonFinite, std::string("'root.") + key + "' must hold finite numbers");
  return std::nullopt;
}

constexpr double kMaxQuaternionNormError = 0.01;  // a unit quaternion sent in float32 is within 1e-6

/// A pose frame's `skeleton` (absent: none), or why it is refused. A source that names one
/// in every frame reuses the string's memory.
std::optional<Rejection> read_skeleton(const msgpack::object* o, std::optional<std::string>& skeleton) {
  if (!o) {
    skeleton.reset();
    return std::nullopt;
  }
  if (o->type != msgpack::type::STR) return reject(DecodeError::kWrongType, "'skeleton' must be a string");
  const std::string_view name(o->via.str.ptr, o->via.str.size);
  if (!valid_name(name)) return reject(DecodeError::kBadValue, "'skeleton' must be 1 to 64 of A-Z, a-z, 0-9, '_', '.', '-'");
  if (skeleton) skeleton->assign(name);
  else skeleton.emplace(name);
  return std::nullopt;
}

double quaternion_norm(const RootWire& w) {
  return std::sqrt(w.quat_xyzw[0] * w.quat_xyzw[0] + w.quat_xyzw[1] * w.quat_xyzw[1] +
                   w.quat_xyzw[2] * w.quat_xyzw[2] + w.quat_xyzw[3] * w.quat_xyzw[3]);
}

}  // namespace

std::optional<Rejection> check_root(const RootWire& root) {
  for (double v : root.position_m)
    if (!std::isfinite(v)) return reject(DecodeError::kNonFinite, "'root.position_m' must hold finite numbers");
  const double norm = quaternion_norm(root);
  if (!(std::abs(norm - 1.0) <= kMaxQuaternionNormError))
    return reject(DecodeError::kBadValue, "'root.quat_xyzw' must be a unit quaternion, its norm is " + std::to_string(norm));
  return std::nullopt;
}

namespace {

/// A pose frame's `root` (absent: none), its quaternion normalised; or why it is refused.
std::optional<Rejection> read_root(const msgpack::object* o, std::optional<RootWire>& root) {
  root.reset();
  if (!o) return std::nullopt;
  auto view = MapView::of(*o);
  if (std::holds_alternative<Rejection>(view)) return reject(DecodeError::kWrongType, "'root' must be a map");
  const MapView& m = std::get<MapView>(view);
  RootWire w;
  if (auto e = fixed_numbers(m.find("position_m"), "position_m", w.position_m.data(), 3)) return e;
  if (auto e = fixed_numbers(m.find("quat_xyzw"), "quat_xyzw", w.quat_xyzw.data(), 4)) return e;
  if (auto e = check_root(w)) return e;
  const double norm = quaternion_norm(w);
  for (double& c : w.quat_xyzw) c /= norm;
  root = w;
  return std::nullopt;
}

}  // namespace

struct PoseDecoder::Scratch {
  msgpack::zone zone;
};

PoseDecoder::PoseDecoder() : scratch_(std::make_unique<Scratch>()) {}
PoseDecoder::~PoseDecoder() = default;
PoseDecoder::PoseDecoder(PoseDecoder&&) noexcept = default;
PoseDecoder& PoseDecoder::operator=(PoseDecoder&&) noexcept = default;

std::optional<Rejection> PoseDecoder::decode(std::string_view topic,
                                             std::span<const std::uint8_t> payload,
                                             std::size_t max_payload) {
  PoseFrame& f = frame_;
  return read_map(payload, max_payload, scratch_->zone, [&](Reader& r) -> std::optional<Rejection> {
    if (auto e = check_header(r, topic, "pose/", f.stream)) return e;
    if (const auto* seq = r.need("seq"); seq && seq->type == msgpack::type::NEGATIVE_INTEGER)
      return reject(DecodeError::kWrongType, "'seq' must not be negative");
    f.seq = r.uint("seq");
    f.t = r.number("t");
    r.numbers_into("q", f.q);
    if (r.error) return r.error;
    if (!std::isfinite(f.t)) return reject(DecodeError::kNonFinite, "'t' must be finite");
    for (size_t i = 0; i < f.q.size(); ++i)
      if (std::isinf(f.q[i]))
        return reject(DecodeError::kNonFinite, "q[" + std::to_string(i) + "] is infinite");
    if (auto e = read_root(r.map.find("root"), f.root)) return e;
    if (auto e = read_skeleton(r.map.find("skeleton"), f.skeleton)) return e;
    const auto* ch = r.map.find("channels");
    if (!ch) {  // keep the names' memory for the next frame that has them
      if (f.channels) spare_names_ = std::move(*f.channels);
      f.channels.reset();
      return std::nullopt;
    }
    if (ch->type != msgpack::type::ARRAY)
      return reject(DecodeError::kWrongType, "'channels' must be an array of strings");
    auto& names = f.channels ? *f.channels : f.channels.emplace(std::move(spare_names_));
    names.resize(ch->via.array.size);
    for (uint32_t i = 0; i < ch->via.array.size; ++i) {
      const auto& o = ch->via.array.ptr[i];
      if (o.type != msgpack::type::STR)
        return reject(DecodeError::kWrongType, "'channels' must be an array of strings");
      names[i].assign(o.via.str.ptr, o.via.str.size);
    }
    if (names.size() != f.q.size())
      return reject(DecodeError::kBadValue, "'channels' names " + std::to_string(names.size()) +
                                                " channels but 'q' has " +
                                                std::to_string(f.q.size()));
    return std::nullopt;
  }, kPoseLimits);
}

Decoded<PoseFrame> decode_pose(std::string_view topic, std::span<const std::uint8_t> payload,
                               std::size_t max_payload) {
  PoseDecoder decoder;
  if (auto rejected = decoder.decode(topic, payload, max_payload)) return *std::move(rejected);
  return std::move(decoder.frame_);
}

std::vector<std::uint8_t> encode_pose(const PoseFrame& f) {
  return packed([&](Packer& pk) {
    pk.pack_map(5 + f.channels.has_value() + f.root.has_value() + f.skeleton.has_value());
    field(pk, "v", kVersion);
    field(pk, "stream", f.stream);
    field(pk, "seq", f.seq);
    field(pk, "t", f.t);
    field(pk, "q", f.q);
    if (f.channels) field(pk, "channels", *f.channels);
    if (f.root) {
      pk.pack(std::string_view("root"));
      pk.pack_map(2);
      field(pk, "position_m", std::vector<double>(f.root->position_m.begin(), f.root->position_m.end()));
      field(pk, "quat_xyzw", std::vector<double>(f.root->quat_xyzw.begin(), f.root->quat_xyzw.end()));
    }
    if (f.skeleton) field(pk, "skeleton", *f.skeleton);
  });
}

namespace {

/// The forecast's optional 3D blocks, where present.
void read_3d(Reader& r, ForecastMessage& m) {
  for (auto [key, out] : {std::pair{"root_position", &m.root_position}, {"root_position_std", &m.root_position_std},
                          {"root_heading", &m.root_heading}, {"root_heading_std", &m.root_heading_std},
                          {"position", &m.position}, {"position_std", &m.position_std},
                          {"position_now", &m.position_now}})
    if (r.map.find(key)) r.numbers_into(key, *out);
  if (r.map.find("p")) m.p = static_cast<int>(r.uint("p"));
  if (r.map.find("skeleton")) m.skeleton = r.str("skeleton");
}

/// Each 3D block present holds what n and p say.
Decoded<ForecastMessage> check_3d(ForecastMessage& m) {
  const auto n = static_cast<std::size_t>(m.n), joints = static_cast<std::size_t>(m.p);
  for (auto [key, v, size] : {std::tuple{"root_position", &m.root_position, 3 * n},
                              {"root_position_std", &m.root_position_std, 3 * n},
                              {"root_heading", &m.root_heading, n},
                              {"root_heading_std", &m.root_heading_std, n},
                              {"position", &m.position, 3 * n * joints},
                              {"position_std", &m.position_std, 3 * n * joints},
                              {"position_now", &m.position_now, 3 * joints}})
    if (!v->empty() && v->size() != size)
      return reject(DecodeError::kBadValue, std::string("'") + key + "' must hold " + std::to_string(size) +
                                                " values (n = " + std::to_string(n) + ", p = " + std::to_string(joints) +
                                                "), it holds " + std::to_string(v->size()));
  return std::move(m);
}

}  // namespace

Decoded<ForecastMessage> decode_forecast(std::string_view topic,
                                         std::span<const std::uint8_t> payload,
                                         std::size_t max_payload) {
  return decode_map<ForecastMessage>(
      payload, max_payload, [&](Reader& r) -> Decoded<ForecastMessage> {
        ForecastMessage m;
        if (auto e = check_header(r, topic, "forecast/", m.stream)) return *e;
        m.seq = r.uint("seq");
        m.t = r.number("t");
        m.dt = r.number("dt");
        m.n = static_cast<int>(r.uint("n"));
        m.d = static_cast<int>(r.uint("d"));
        m.mean = r.numbers<float>("mean");
        m.std = r.numbers<float>("std");
        m.phase = r.number("phase");
        m.omega = r.number("omega");
        m.style = r.numbers<double>("style");
        m.status = r.str("status");
        if (r.map.find("q")) m.observed = r.numbers<double>("q");
        read_3d(r, m);
        if (r.error) return *r.error;
        const auto cells = static_cast<std::size_t>(m.n) * static_cast<std::size_t>(m.d);
        if (m.mean.size() != cells || m.std.size() != cells)
          return reject(DecodeError::kBadValue,
                        "'mean' and 'std' must hold n * d = " + std::to_string(cells) + " values");
        return check_3d(m);
      });
}

void encode_forecast(const ForecastView& m, std::vector<std::uint8_t>& out) {
  ByteSink sink(out);
  Packer pk(sink);
  const std::size_t blocks = !m.root_position.empty() + !m.root_position_std.empty() + !m.root_heading.empty() +
                             !m.root_heading_std.empty() + !m.position.empty() + !m.position_std.empty() +
                             !m.position_now.empty();
  const bool joints = !m.position.empty() || !m.position_std.empty();
  pk.pack_map(static_cast<uint32_t>(13 + !m.observed.empty() + blocks + joints + !m.skeleton.empty()));
  field(pk, "v", kVersion);
  field(pk, "stream", m.stream);
  field(pk, "seq", m.seq);
  field(pk, "t", m.t);
  field(pk, "dt", m.dt);
  field(pk, "n", m.n);
  field(pk, "d", m.d);
  field(pk, "mean", m.mean);
  field(pk, "std", m.std);
  field(pk, "phase", m.phase);
  field(pk, "omega", m.omega);
  field(pk, "style", m.style);
  field(pk, "status", m.status);
  if (!m.observed.empty()) field(pk, "q", m.observed);
  for (auto [key, v] : {std::pair{"root_position", m.root_position}, {"root_position_std", m.root_position_std},
                        {"root_heading", m.root_heading}, {"root_heading_std", m.root_heading_std},
                        {"position", m.position}, {"position_std", m.position_std},
                        {"position_now", m.position_now}})
    if (!v.empty()) field(pk, key, v);
  if (joints) field(pk, "p", m.p);
  if (!m.skeleton.empty()) field(pk, "skeleton", m.skeleton);
  sink.finish();
}

std::vector<std::uint8_t> encode_forecast(const ForecastMessage& m) {
  std::vector<std::uint8_t> out;
  encode_forecast(ForecastView{m.stream, m.seq, m.t, m.dt, m.n, m.d, m.mean, m.std, m.phase, m.omega, m.style,
                               m.status, m.observed, m.root_position, m.root_position_std, m.root_heading,
                               m.root_heading_std, m.p, m.position, m.position_std, m.skeleton, m.position_now},
                  out);
  return out;
}

}  // namespace phasecast::proto
