// Internal to proto/: the msgpack plumbing every codec shares. A sink that writes into a
// reused byte vector, bulk float arrays, bounded unpacking, typed field reads that reject
// with the protocol's reasons, and the "key": value writers.
#pragma once

#include <algorithm>
#include <cstring>
#include <msgpack.hpp>
#include <optional>
#include <span>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "phasecast/proto/messages.h"

namespace phasecast::proto::codec {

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

inline Rejection reject(DecodeError e, std::string detail) { return Rejection{e, std::move(detail)}; }

/// How large the containers of one message may be: msgpack refuses a header beyond them
/// before it reads (or allocates for) one element, so decoding costs at most what they
/// allow, whatever the payload.
struct UnpackLimits {
  std::size_t array, map, str, depth;
};
/// Forecasts, control and status: a status lists every stream.
inline constexpr UnpackLimits kMessageLimits{1 << 22, 1024, 1 << 16, 8};
/// A pose frame: a map of a few keys whose arrays (q, channels) hold at most
/// kMaxPoseValues, one level deep. A 1 MiB payload of a million small ints took 90 ms to
/// unpack; within these a pose frame takes at most 16 x 4096 elements.
inline constexpr UnpackLimits kPoseLimits{kMaxPoseValues, 16, 1024, 3};

/// Unpack exactly one msgpack object covering the whole payload into `zone` (which the
/// caller may reuse: clearing it keeps its first chunk), within `limits`, so that a
/// hostile message cannot make us allocate or work without bound.
std::variant<msgpack::object, Rejection> unpack(std::span<const std::uint8_t> payload, std::size_t max_payload,
                                                msgpack::zone& zone, const UnpackLimits& limits = kMessageLimits);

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

bool as_number(const msgpack::object& o, double& out);

std::string type_name(const msgpack::object& o);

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
                                      std::string& stream);

/// Unpack into `zone`, require a map, and hand its fields to `fill`, which reads the message.
template <typename Fill>
auto read_map(std::span<const std::uint8_t> payload, std::size_t max_payload, msgpack::zone& zone, Fill&& fill,
              const UnpackLimits& limits = kMessageLimits) -> decltype(fill(std::declval<Reader&>())) {
  auto unpacked = unpack(payload, max_payload, zone, limits);
  if (auto* rej = std::get_if<Rejection>(&unpacked)) return *rej;
  auto view = MapView::of(std::get<msgpack::object>(unpacked));
  if (auto* rej = std::get_if<Rejection>(&view)) return *rej;
  Reader r{std::get<MapView>(view), std::nullopt};
  return fill(r);
}

/// A zone's first chunk for a payload: no msgpack value is shorter than a byte, and none
/// takes more than a 16-byte object for it (a map's key and value, 32 for two bytes), so
/// the one chunk holds the whole message's objects. A zone of msgpack's default 8 KB
/// chunks grew through chunks of up to 64 KB for a 30-step forecast with every output
/// (53 KB), freed them, and the heap gave the pages back: 309 us a decode, 57 with the one
/// chunk (`phasecast_bench --benchmark_filter=DecodeForecast`). Beyond kMaxChunk (a 1 MiB
/// payload) the zone grows as msgpack's does.
inline std::size_t zone_chunk_bytes(std::size_t payload_bytes) {
  constexpr std::size_t kMaxChunk = 16 << 20, kSlack = 4096;
  return std::min(kMaxChunk, 16 * std::min(payload_bytes, kMaxChunk) + kSlack);
}

/// The same with a zone of its own, for messages decoded once (forecasts, control, status).
template <typename T, typename Fill>
Decoded<T> decode_map(std::span<const std::uint8_t> payload, std::size_t max_payload, Fill&& fill) {
  msgpack::zone zone(zone_chunk_bytes(std::min(payload.size(), max_payload)));
  return read_map(payload, max_payload, zone, std::forward<Fill>(fill));
}

// One "key": value entry of a map; numbers as float64, the forecast arrays as float32.
void pack_value(Packer& pk, int v);
void pack_value(Packer& pk, std::uint64_t v);
void pack_value(Packer& pk, double v);
void pack_value(Packer& pk, const std::string& v);
void pack_value(Packer& pk, const std::vector<std::string>& v);
void pack_value(Packer& pk, const std::vector<double>& v);
void pack_value(Packer& pk, bool v);
void pack_value(Packer& pk, std::string_view v);
void pack_value(Packer& pk, std::span<const double> v);
void pack_value(Packer& pk, std::span<const float> v);

template <typename T>
void field(Packer& pk, const char* k, const T& value) {
  pk.pack(std::string_view(k));
  pack_value(pk, value);
}


}  // namespace phasecast::proto::codec
