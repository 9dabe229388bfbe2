#include "phasecast/proto/messages.h"

#include <cmath>
#include <cstring>
#include <type_traits>
#include <map>
#include <memory>
#include <msgpack.hpp>

namespace phasecast::proto {

namespace {

/// msgpack output straight into a byte vector, overwriting it from the start: it grows
/// by doubling and is cut to the written size by finish(). A buffer that held a message
/// of the same size before is neither reallocated nor cleared (no memset of 17 KB).
class ByteSink {
 public:
  explicit ByteSink(std::vector<std::uint8_t>& out) : out_(out) {}
  void write(const char* p, std::size_t n) { std::memcpy(reserve(n), p, n), size_ += n; }
  /// Room for n more bytes at the end; the caller writes them and calls advance(n).
  std::uint8_t* reserve(std::size_t n) {
    if (size_ + n > out_.size()) out_.resize(std::max(2 * out_.size(), size_ + n + 256));
    return out_.data() + size_;
  }
  void advance(std::size_t n) { size_ += n; }
  void finish() { out_.resize(size_); }

 private:
  std::vector<std::uint8_t>& out_;
  std::size_t size_ = 0;
};

/// A msgpack packer that also exposes its sink, for the bulk float arrays of a forecast.
class Packer : public msgpack::packer<ByteSink> {
 public:
  explicit Packer(ByteSink& sink) : msgpack::packer<ByteSink>(sink), sink_(sink) {}
  ByteSink& sink() { return sink_; }

 private:
  ByteSink& sink_;
};

/// msgpack float32 / float64 values (0xca / 0xcb, big-endian), many at once.
template <typename T>
void pack_floats(Packer& pk, std::span<const T> v) {
  static_assert(sizeof(T) == 4 || sizeof(T) == 8);
  using Bits = std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>;
  pk.pack_array(static_cast<uint32_t>(v.size()));
  constexpr std::size_t kBytes = 1 + sizeof(T);
  std::uint8_t* p = pk.sink().reserve(kBytes * v.size());
  for (T x : v) {
    Bits bits;
    std::memcpy(&bits, &x, sizeof bits);
    if constexpr (sizeof(T) == 4) {
      bits = __builtin_bswap32(bits);
      *p = 0xca;
    } else {
      bits = __builtin_bswap64(bits);
      *p = 0xcb;
    }
    std::memcpy(p + 1, &bits, sizeof bits);
    p += kBytes;
  }
  pk.sink().advance(kBytes * v.size());
}

/// Runs `fill(packer)` into a fresh vector.
template <typename Fill>
std::vector<std::uint8_t> packed(Fill&& fill) {
  std::vector<std::uint8_t> out;
  ByteSink sink(out);
  Packer pk(sink);
  fill(pk);
  sink.finish();
  return out;
}

Rejection reject(DecodeError e, std::string detail) { return Rejection{e, std::move(detail)}; }

/// Unpack exactly one msgpack object covering the whole payload into `zone` (which the
/// caller may reuse: clearing it keeps its first chunk), within sane limits so that a
/// hostile message cannot make us allocate without bound.
std::variant<msgpack::object, Rejection> unpack(std::span<const std::uint8_t> payload,
                                                std::size_t max_payload, msgpack::zone& zone) {
  if (payload.size() > max_payload)
    return reject(DecodeError::kOversized, "payload of " + std::to_string(payload.size()) +
                                               " bytes exceeds the limit of " +
                                               std::to_string(max_payload));
  const msgpack::unpack_limit limit(/*array=*/1 << 22, /*map=*/1024, /*str=*/1 << 16,
                                    /*bin=*/1 << 24, /*ext=*/0,
                                    /*depth=*/8);
  std::size_t offset = 0;
  bool referenced = false;
  zone.clear();
  try {
    msgpack::object o = msgpack::unpack(zone, reinterpret_cast<const char*>(payload.data()),
                                        payload.size(), offset, referenced, nullptr, nullptr, limit);
    if (offset != payload.size())
      return reject(DecodeError::kNotMsgpack,
                    std::to_string(payload.size() - offset) + " bytes after the message");
    return o;
  } catch (const msgpack::insufficient_bytes&) {
    return reject(DecodeError::kTruncated, "payload ends inside a msgpack value");
  } catch (const std::exception& e) {
    return reject(DecodeError::kNotMsgpack, std::string("not msgpack: ") + e.what());
  }
}

/// The string-keyed entries of a msgpack map (unknown keys are simply not looked up; of
/// a key given twice the first counts). Looks keys up in the map itself: a protocol map
/// has a handful of keys, and nothing is allocated.
class MapView {
 public:
  static std::variant<MapView, Rejection> of(const msgpack::object& o) {
    if (o.type != msgpack::type::MAP)
      return reject(DecodeError::kNotAMap, "payload is not a msgpack map");
    return MapView(o.via.map);
  }
  const msgpack::object* find(std::string_view key) const {
    for (uint32_t i = 0; i < map_.size; ++i) {
      const auto& kv = map_.ptr[i];
      if (kv.key.type == msgpack::type::STR &&
          std::string_view(kv.key.via.str.ptr, kv.key.via.str.size) == key)
        return &kv.val;
    }
    return nullptr;
  }

 private:
  explicit MapView(const msgpack::object_map& map) : map_(map) {}
  msgpack::object_map map_;
};

bool as_number(const msgpack::object& o, double& out) {
  switch (o.type) {
    case msgpack::type::FLOAT32:
    case msgpack::type::FLOAT64:
      out = o.via.f64;
      return true;
    case msgpack::type::POSITIVE_INTEGER:
      out = static_cast<double>(o.via.u64);
      return true;
    case msgpack::type::NEGATIVE_INTEGER:
      out = static_cast<double>(o.via.i64);
      return true;
    default:
      return false;
  }
}

std::string type_name(const msgpack::object& o) {
  switch (o.type) {
    case msgpack::type::NIL:
      return "nil";
    case msgpack::type::BOOLEAN:
      return "bool";
    case msgpack::type::POSITIVE_INTEGER:
      return "uint";
    case msgpack::type::NEGATIVE_INTEGER:
      return "negative int";
    case msgpack::type::FLOAT32:
    case msgpack::type::FLOAT64:
      return "float";
    case msgpack::type::STR:
      return "str";
    case msgpack::type::BIN:
      return "bin";
    case msgpack::type::ARRAY:
      return "array";
    case msgpack::type::MAP:
      return "map";
    default:
      return "ext";
  }
}

/// Typed field access with the protocol's error reasons.
struct Reader {
  const MapView& map;
  std::optional<Rejection> error;

  const msgpack::object* need(const char* key) {
    if (error) return nullptr;
    const msgpack::object* o = map.find(key);
    if (!o) error = reject(DecodeError::kMissingKey, std::string("missing key '") + key + "'");
    return o;
  }
  void wrong(const char* key, const char* expected, const msgpack::object& o) {
    if (!error)
      error = reject(DecodeError::kWrongType,
                     std::string("'") + key + "' must be " + expected + ", got " + type_name(o));
  }
  std::uint64_t uint(const char* key) {
    const auto* o = need(key);
    if (!o) return 0;
    if (o->type != msgpack::type::POSITIVE_INTEGER) {
      wrong(key, "an unsigned integer", *o);
      return 0;
    }
    return o->via.u64;
  }
  double number(const char* key) {
    const auto* o = need(key);
    double v = 0.0;
    if (o && !as_number(*o, v)) wrong(key, "a number", *o);
    return v;
  }
  /// The string at `key` into `out` (its memory reused).
  void str_into(const char* key, std::string& out) {
    out.clear();
    const auto* o = need(key);
    if (!o) return;
    if (o->type != msgpack::type::STR) return wrong(key, "a string", *o);
    out.assign(o->via.str.ptr, o->via.str.size);
  }
  std::string str(const char* key) {
    std::string out;
    str_into(key, out);
    return out;
  }
  /// The array of numbers at `key` into `out` (its memory reused).
  template <typename T>
  void numbers_into(const char* key, std::vector<T>& out) {
    out.clear();
    const auto* o = need(key);
    if (!o) return;
    if (o->type != msgpack::type::ARRAY) return wrong(key, "an array of numbers", *o);
    out.resize(o->via.array.size);
    for (uint32_t i = 0; i < o->via.array.size; ++i) {
      double v = 0.0;
      if (!as_number(o->via.array.ptr[i], v)) {
        out.clear();
        return wrong(key, "an array of numbers", o->via.array.ptr[i]);
      }
      out[i] = static_cast<T>(v);
    }
  }
  template <typename T>
  std::vector<T> numbers(const char* key) {
    std::vector<T> out;
    numbers_into(key, out);
    return out;
  }
};

/// Common header: version, stream id, and the topic `<prefix><stream>`.
std::optional<Rejection> check_header(Reader& r, std::string_view topic, std::string_view prefix,
                                      std::string& stream) {
  const auto* v = r.need("v");
  if (r.error) return r.error;
  if (v->type != msgpack::type::POSITIVE_INTEGER)
    return reject(DecodeError::kWrongType, "'v' must be an integer");
  if (v->via.u64 != static_cast<std::uint64_t>(kVersion))
    return reject(DecodeError::kUnknownVersion, "protocol version " + std::to_string(v->via.u64) +
                                                    " (this daemon speaks " +
                                                    std::to_string(kVersion) + ")");
  r.str_into("stream", stream);
  if (r.error) return r.error;
  if (!valid_stream_id(stream))
    return reject(DecodeError::kInvalidStream, "stream id must match [A-Za-z0-9_.-]{1,64}");
  if (topic.substr(0, prefix.size()) != prefix || topic.substr(prefix.size()) != stream)
    return reject(DecodeError::kTopicMismatch, "topic '" + std::string(topic.substr(0, 80)) +
                                                   "' does not match stream '" + stream + "'");
  return std::nullopt;
}

/// Unpack into `zone`, require a map, and hand its fields to `fill`, which reads the message.
template <typename Fill>
auto read_map(std::span<const std::uint8_t> payload, std::size_t max_payload, msgpack::zone& zone,
              Fill&& fill) -> decltype(fill(std::declval<Reader&>())) {
  auto unpacked = unpack(payload, max_payload, zone);
  if (auto* rej = std::get_if<Rejection>(&unpacked)) return *rej;
  auto view = MapView::of(std::get<msgpack::object>(unpacked));
  if (auto* rej = std::get_if<Rejection>(&view)) return *rej;
  Reader r{std::get<MapView>(view), std::nullopt};
  return fill(r);
}

/// The same with a zone of its own, for messages decoded once (forecasts, control, status).
template <typename T, typename Fill>
Decoded<T> decode_map(std::span<const std::uint8_t> payload, std::size_t max_payload, Fill&& fill) {
  msgpack::zone zone;
  return read_map(payload, max_payload, zone, std::forward<Fill>(fill));
}

// One "key": value entry of a map; numbers as float64, the forecast arrays as float32.
void pack_value(Packer& pk, int v) { pk.pack(v); }
void pack_value(Packer& pk, std::uint64_t v) { pk.pack(v); }
void pack_value(Packer& pk, double v) { pk.pack_double(v); }
void pack_value(Packer& pk, const std::string& v) { pk.pack(v); }
void pack_value(Packer& pk, const std::vector<std::string>& v) { pk.pack(v); }
void pack_value(Packer& pk, const std::vector<double>& v);
void pack_value(Packer& pk, bool v) { pk.pack(v); }
void pack_value(Packer& pk, std::string_view v) { pk.pack(v); }
void pack_value(Packer& pk, std::span<const double> v) { pack_floats(pk, v); }
void pack_value(Packer& pk, std::span<const float> v) { pack_floats(pk, v); }

template <typename T>
void field(Packer& pk, const char* k, const T& value) {
  pk.pack(std::string_view(k));
  pack_value(pk, value);
}

void pack_value(Packer& pk, const std::vector<double>& v) { pack_value(pk, std::span<const double>(v)); }

}  // namespace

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

bool valid_stream_id(std::string_view id) {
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
  });
}

Decoded<PoseFrame> decode_pose(std::string_view topic, std::span<const std::uint8_t> payload,
                               std::size_t max_payload) {
  PoseDecoder decoder;
  if (auto rejected = decoder.decode(topic, payload, max_payload)) return *std::move(rejected);
  return std::move(decoder.frame_);
}

std::vector<std::uint8_t> encode_pose(const PoseFrame& f) {
  return packed([&](Packer& pk) {
    pk.pack_map(f.channels ? 6 : 5);
    field(pk, "v", kVersion);
    field(pk, "stream", f.stream);
    field(pk, "seq", f.seq);
    field(pk, "t", f.t);
    field(pk, "q", f.q);
    if (f.channels) field(pk, "channels", *f.channels);
  });
}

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
        if (r.error) return *r.error;
        const auto cells = static_cast<std::size_t>(m.n) * static_cast<std::size_t>(m.d);
        if (m.mean.size() != cells || m.std.size() != cells)
          return reject(DecodeError::kBadValue,
                        "'mean' and 'std' must hold n * d = " + std::to_string(cells) + " values");
        return m;
      });
}

void encode_forecast(const ForecastView& m, std::vector<std::uint8_t>& out) {
  ByteSink sink(out);
  Packer pk(sink);
  pk.pack_map(14);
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
  field(pk, "q", m.observed);
  sink.finish();
}

std::vector<std::uint8_t> encode_forecast(const ForecastMessage& m) {
  std::vector<std::uint8_t> out;
  encode_forecast(ForecastView{m.stream, m.seq, m.t, m.dt, m.n, m.d, m.mean, m.std, m.phase,
                               m.omega, m.style, m.status, m.observed},
                  out);
  return out;
}

Decoded<ControlRequest> decode_control(std::span<const std::uint8_t> payload,
                                       std::size_t max_payload) {
  return decode_map<ControlRequest>(
      payload, max_payload, [&](Reader& r) -> Decoded<ControlRequest> {
        ControlRequest c;
        c.cmd = r.str("cmd");
        if (r.error) return *r.error;
        if (c.cmd != "status" && c.cmd != "reset" && c.cmd != "reload")
          return reject(DecodeError::kBadValue,
                        "unknown command '" + c.cmd + "' (expected status, reset or reload)");
        if (const auto* s = r.map.find("stream")) {
          if (s->type != msgpack::type::STR)
            return reject(DecodeError::kWrongType, "'stream' must be a string");
          c.stream = std::string(s->via.str.ptr, s->via.str.size);
          if (!valid_stream_id(*c.stream))
            return reject(DecodeError::kInvalidStream, "stream id must match [A-Za-z0-9_.-]{1,64}");
        }
        if (const auto* m = r.map.find("model")) {
          if (m->type != msgpack::type::STR || m->via.str.size == 0)
            return reject(DecodeError::kWrongType, "'model' must be a non-empty string (a model file path)");
          c.model = std::string(m->via.str.ptr, m->via.str.size);
        }
        if (c.cmd == "reset" && !c.stream)
          return reject(DecodeError::kMissingKey, "'reset' needs a 'stream'");
        return c;
      });
}

std::vector<std::uint8_t> encode_control(const ControlRequest& c) {
  return packed([&](Packer& pk) {
    pk.pack_map(1 + c.stream.has_value() + c.model.has_value());
    field(pk, "cmd", c.cmd);
    if (c.stream) field(pk, "stream", *c.stream);
    if (c.model) field(pk, "model", *c.model);
  });
}

namespace {

void pack_status(Packer& pk, const DaemonStatus& s) {
  pk.pack_map(12);
  field(pk, "v", kVersion);
  field(pk, "uptime_s", s.uptime_s);
  field(pk, "rss_bytes", s.rss_bytes);
  field(pk, "model", s.model);
  field(pk, "channels", s.channels);
  field(pk, "threads", s.threads);
  field(pk, "frames_in", s.frames_in);
  field(pk, "forecasts_out", s.forecasts_out);
  field(pk, "streams_created", s.streams_created);
  field(pk, "streams_expired", s.streams_expired);
  pk.pack(std::string_view("dropped"));
  pk.pack_map(static_cast<uint32_t>(s.dropped.size()));
  for (const auto& [reason, count] : s.dropped) field(pk, reason.c_str(), count);
  pk.pack(std::string_view("streams"));
  pk.pack_array(static_cast<uint32_t>(s.streams.size()));
  for (const StreamStatus& st : s.streams) {
    pk.pack_map(11);
    field(pk, "stream", st.stream);
    field(pk, "frames", st.frames);
    field(pk, "forecasts", st.forecasts);
    field(pk, "dropped", st.dropped);
    field(pk, "last_seq", st.last_seq);
    field(pk, "last_t", st.last_t);
    field(pk, "idle_s", st.idle_s);
    field(pk, "status", st.status);
    field(pk, "phase", st.phase);
    field(pk, "omega", st.omega);
    field(pk, "error", st.error);
  }
}

Decoded<DaemonStatus> read_status(Reader& r) {
  DaemonStatus s;
  if (const auto* v = r.need("v"); v && (v->type != msgpack::type::POSITIVE_INTEGER ||
                                         v->via.u64 != static_cast<std::uint64_t>(kVersion)))
    return reject(DecodeError::kUnknownVersion, "status of an unknown protocol version");
  s.uptime_s = r.number("uptime_s");
  if (r.map.find("rss_bytes")) s.rss_bytes = r.uint("rss_bytes");
  s.model = r.str("model");
  if (const auto* ch = r.map.find("channels"); ch && ch->type == msgpack::type::ARRAY)
    for (uint32_t i = 0; i < ch->via.array.size; ++i)
      if (ch->via.array.ptr[i].type == msgpack::type::STR)
        s.channels.emplace_back(ch->via.array.ptr[i].via.str.ptr, ch->via.array.ptr[i].via.str.size);
  s.threads = static_cast<int>(r.uint("threads"));
  s.frames_in = r.uint("frames_in");
  s.forecasts_out = r.uint("forecasts_out");
  s.streams_created = r.uint("streams_created");
  s.streams_expired = r.uint("streams_expired");
  if (r.error) return *r.error;
  const auto* dropped = r.need("dropped");
  const auto* streams = r.need("streams");
  if (r.error) return *r.error;
  if (dropped->type != msgpack::type::MAP)
    return reject(DecodeError::kWrongType, "'dropped' must be a map");
  for (uint32_t i = 0; i < dropped->via.map.size; ++i) {
    const auto& kv = dropped->via.map.ptr[i];
    if (kv.key.type != msgpack::type::STR || kv.val.type != msgpack::type::POSITIVE_INTEGER)
      return reject(DecodeError::kWrongType, "'dropped' must map reason names to counts");
    s.dropped[std::string(kv.key.via.str.ptr, kv.key.via.str.size)] = kv.val.via.u64;
  }
  if (streams->type != msgpack::type::ARRAY)
    return reject(DecodeError::kWrongType, "'streams' must be an array");
  for (uint32_t i = 0; i < streams->via.array.size; ++i) {
    auto view = MapView::of(streams->via.array.ptr[i]);
    if (auto* rej = std::get_if<Rejection>(&view)) return *rej;
    Reader e{std::get<MapView>(view), std::nullopt};
    StreamStatus st;
    st.stream = e.str("stream");
    st.frames = e.uint("frames");
    st.forecasts = e.uint("forecasts");
    st.dropped = e.uint("dropped");
    st.last_seq = e.uint("last_seq");
    st.last_t = e.number("last_t");
    st.idle_s = e.number("idle_s");
    st.status = e.str("status");
    st.phase = e.number("phase");
    st.omega = e.number("omega");
    st.error = e.str("error");
    if (e.error) return *e.error;
    s.streams.push_back(std::move(st));
  }
  return s;
}

}  // namespace

std::vector<std::uint8_t> encode_status(const DaemonStatus& status) {
  return packed([&](Packer& pk) { pack_status(pk, status); });
}

Decoded<DaemonStatus> decode_status(std::span<const std::uint8_t> payload, std::size_t max_payload) {
  return decode_map<DaemonStatus>(payload, max_payload, read_status);
}

std::vector<std::uint8_t> encode_control_reply(const ControlReply& c) {
  return packed([&](Packer& pk) {
    pk.pack_map(1 + !c.ok + c.status.has_value() + c.existed.has_value() + c.model.has_value());
    field(pk, "ok", c.ok);
    if (!c.ok) field(pk, "error", c.error);
    if (c.existed) field(pk, "existed", *c.existed);
    if (c.model) field(pk, "model", *c.model);
    if (c.status) {
      pk.pack(std::string_view("status"));
      pack_status(pk, *c.status);
    }
  });
}

Decoded<ControlReply> decode_control_reply(std::span<const std::uint8_t> payload,
                                           std::size_t max_payload) {
  return decode_map<ControlReply>(payload, max_payload, [](Reader& r) -> Decoded<ControlReply> {
    ControlReply c;
    const auto* ok = r.need("ok");
    if (r.error) return *r.error;
    if (ok->type != msgpack::type::BOOLEAN) return reject(DecodeError::kWrongType, "'ok' must be a bool");
    c.ok = ok->via.boolean;
    if (!c.ok) c.error = r.str("error");
    if (const auto* e = r.map.find("existed"); e && e->type == msgpack::type::BOOLEAN)
      c.existed = e->via.boolean;
    if (r.map.find("model")) c.model = r.str("model");
    if (const auto* st = r.map.find("status")) {
      auto view = MapView::of(*st);
      if (auto* rej = std::get_if<Rejection>(&view)) return *rej;
      Reader sr{std::get<MapView>(view), std::nullopt};
      auto decoded = read_status(sr);
      if (auto* rej = std::get_if<Rejection>(&decoded)) return *rej;
      c.status = std::move(std::get<DaemonStatus>(decoded));
    }
    if (r.error) return *r.error;
    return c;
  });
}

}  // namespace phasecast::proto
