/// @file
/// Model files a loader must refuse, made inside the test: a valid file with one number of
/// its payload replaced and the checksum made right again (what a bug or an attacker with
/// write access, not a disk error, would produce).
#pragma once

#include <zlib.h>

#include <msgpack.hpp>
#include <string>
#include <variant>
#include <vector>

namespace phasecast::test {

/// One step into a msgpack value: a map key or an array index.
using MsgpackStep = std::variant<std::string, int>;

inline msgpack::object& step_into(msgpack::object& o, const MsgpackStep& step) {
  if (const auto* key = std::get_if<std::string>(&step)) {
    for (uint32_t i = 0; i < o.via.map.size; ++i) {
      auto& kv = o.via.map.ptr[i];
      if (kv.key.type == msgpack::type::STR && std::string(kv.key.via.str.ptr, kv.key.via.str.size) == *key)
        return kv.val;
    }
    throw std::runtime_error("model payload has no key '" + *key + "'");
  }
  return o.via.array.ptr[std::get<int>(step)];
}

/// `file` (an encoded model) with the number at `path` in its payload set to `value`
/// (e.g. {"bases", 0, "weights", "data", 5}), and its crc32 recomputed.
inline std::vector<std::uint8_t> with_payload_number(const std::vector<std::uint8_t>& file,
                                                     const std::vector<MsgpackStep>& path, double value) {
  const auto outer = msgpack::unpack(reinterpret_cast<const char*>(file.data()), file.size());
  msgpack::object top = outer.get();
  const msgpack::object& payload = step_into(top, std::string("payload"));
  const auto inner = msgpack::unpack(payload.via.bin.ptr, payload.via.bin.size);
  msgpack::object root = inner.get();
  msgpack::object* at = &root;
  for (const auto& step : path) at = &step_into(*at, step);
  at->type = msgpack::type::FLOAT64;
  at->via.f64 = value;
  msgpack::sbuffer body;
  msgpack::pack(body, root);
  const auto crc = crc32(0L, reinterpret_cast<const Bytef*>(body.data()), static_cast<uInt>(body.size()));
  msgpack::sbuffer out;
  msgpack::packer<msgpack::sbuffer> pk(out);
  pk.pack_map(top.via.map.size);
  for (uint32_t i = 0; i < top.via.map.size; ++i) {
    const auto& kv = top.via.map.ptr[i];
    pk.pack(kv.key);
    const std::string key(kv.key.via.str.ptr, kv.key.via.str.size);
    if (key == "crc32") {
      pk.pack(static_cast<int64_t>(crc));
    } else if (key == "payload") {
      pk.pack_bin(static_cast<uint32_t>(body.size()));
      pk.pack_bin_body(body.data(), static_cast<uint32_t>(body.size()));
    } else {
      pk.pack(kv.val);
    }
  }
  return {reinterpret_cast<const std::uint8_t*>(out.data()), reinterpret_cast<const std::uint8_t*>(out.data()) + out.size()};
}

}  // namespace phasecast::test
