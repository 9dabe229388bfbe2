#include "phasecast/model.h"

#include <msgpack.hpp>
#include <zlib.h>

#include <fstream>
#include <map>

#include "phasecast/error.h"

namespace phasecast {

namespace {

constexpr const char* kMagic = "phasecast-model";
using Packer = msgpack::packer<msgpack::sbuffer>;

void pack_vector(Packer& pk, const Eigen::VectorXd& v) {
  pk.pack_array(static_cast<uint32_t>(v.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i) pk.pack_double(v(i));
}

void pack_matrix(Packer& pk, const Eigen::MatrixXd& m) {
  pk.pack_map(3);
  pk.pack(std::string("rows"));
  pk.pack(static_cast<int64_t>(m.rows()));
  pk.pack(std::string("cols"));
  pk.pack(static_cast<int64_t>(m.cols()));
  pk.pack(std::string("data"));
  pk.pack_array(static_cast<uint32_t>(m.size()));
  for (Eigen::Index i = 0; i < m.size(); ++i) pk.pack_double(m.data()[i]);
}

void pack_value(Packer& pk, double v) { pk.pack_double(v); }
void pack_value(Packer& pk, int64_t v) { pk.pack(v); }
void pack_value(Packer& pk, const std::string& v) { pk.pack(v); }
void pack_value(Packer& pk, const std::vector<std::string>& v) { pk.pack(v); }
void pack_value(Packer& pk, const Eigen::VectorXd& v) { pack_vector(pk, v); }

/// One "key": value entry of a map.
template <typename T>
void field(Packer& pk, const char* key, const T& value) {
  pk.pack(std::string(key));
  pack_value(pk, value);
}

void pack_hyper(Packer& pk, const GpHyper& h) {
  pk.pack_map(4);
  field(pk, "b1_signal_variance", h.signal_variance);
  field(pk, "b2_inv_length_sq", h.inv_length_sq);
  field(pk, "b3_linear_variance", h.linear_variance);
  field(pk, "b4_noise_precision", h.noise_precision);
}

uint32_t crc32_of(const char* data, size_t size) {
  return static_cast<uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(data), static_cast<uInt>(size)));
}

/// Typed access to a msgpack map with errors naming the field path.
class Fields {
 public:
  Fields(const msgpack::object& o, std::string source, std::string path)
      : source_(std::move(source)), path_(std::move(path)) {
    if (o.type != msgpack::type::MAP) fail("", "expected a map");
    for (uint32_t i = 0; i < o.via.map.size; ++i) {
      const auto& kv = o.via.map.ptr[i];
      if (kv.key.type != msgpack::type::STR) fail("", "map keys must be strings");
      fields_.emplace(std::string(kv.key.via.str.ptr, kv.key.via.str.size), &kv.val);
    }
  }

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    const std::string where = path_.empty() ? key : (key.empty() ? path_ : path_ + "." + key);
    throw Error(source_ + ": model field '" + (where.empty() ? "<top>" : where) + "': " + what);
  }

  const msgpack::object& get(const std::string& key) const {
    auto it = fields_.find(key);
    if (it == fields_.end()) fail(key, "missing");
    return *it->second;
  }
  Fields map(const std::string& key) const { return Fields(get(key), source_, join(key)); }

  double number(const std::string& key) const {
    const auto& o = get(key);
    if (o.type == msgpack::type::FLOAT64 || o.type == msgpack::type::FLOAT32) return o.via.f64;
    if (o.type == msgpack::type::POSITIVE_INTEGER) return static_cast<double>(o.via.u64);
    if (o.type == msgpack::type::NEGATIVE_INTEGER) return static_cast<double>(o.via.i64);
    fail(key, "expected a number");
  }
  int64_t integer(const std::string& key) const {
    const auto& o = get(key);
    if (o.type == msgpack::type::POSITIVE_INTEGER) return static_cast<int64_t>(o.via.u64);
    if (o.type == msgpack::type::NEGATIVE_INTEGER) return o.via.i64;
    fail(key, "expected an integer");
  }
  std::string str(const std::string& key) const {
    const auto& o = get(key);
    if (o.type != msgpack::type::STR) fail(key, "expected a string");
    return std::string(o.via.str.ptr, o.via.str.size);
  }
  const msgpack::object_array& array(const std::string& key) const {
    const auto& o = get(key);
    if (o.type != msgpack::type::ARRAY) fail(key, "expected an array");
    return o.via.array;
  }
  std::vector<std::string> strings(const std::string& key) const {
    std::vector<std::string> out;
    const auto& a = array(key);
    for (uint32_t i = 0; i < a.size; ++i) {
      if (a.ptr[i].type != msgpack::type::STR) fail(key, "element " + std::to_string(i) + " is not a string");
      out.emplace_back(a.ptr[i].via.str.ptr, a.ptr[i].via.str.size);
    }
    return out;
  }
  Eigen::VectorXd vector(const std::string& key) const {
    const auto& a = array(key);
    Eigen::VectorXd v(a.size);
    for (uint32_t i = 0; i < a.size; ++i) v(i) = element(key, a.ptr[i], i);
    return v;
  }
  Eigen::MatrixXd matrix(const std::string& key) const {
    const Fields m = map(key);
    const int64_t rows = m.integer("rows"), cols = m.integer("cols");
    const auto& a = m.array("data");
    if (rows < 0 || cols < 0 || static_cast<uint64_t>(rows) * static_cast<uint64_t>(cols) != a.size)
      m.fail("data", "holds " + std::to_string(a.size) + " values, expected rows x cols = " +
                         std::to_string(rows) + " x " + std::to_string(cols));
    Eigen::MatrixXd out(rows, cols);
    for (uint32_t i = 0; i < a.size; ++i) out.data()[i] = m.element("data", a.ptr[i], i);
    return out;
  }
  GpHyper hyper(const std::string& key) const {
    const Fields h = map(key);
    return GpHyper{h.number("b1_signal_variance"), h.number("b2_inv_length_sq"),
                   h.number("b3_linear_variance"), h.number("b4_noise_precision")};
  }
  std::string join(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  const std::string& source() const { return source_; }

 private:
  double element(const std::string& key, const msgpack::object& o, uint32_t i) const {
    if (o.type == msgpack::type::FLOAT64 || o.type == msgpack::type::FLOAT32) return o.via.f64;
    if (o.type == msgpack::type::POSITIVE_INTEGER) return static_cast<double>(o.via.u64);
    if (o.type == msgpack::type::NEGATIVE_INTEGER) return static_cast<double>(o.via.i64);
    fail(key, "element " + std::to_string(i) + " is not a number");
  }

  std::string source_, path_;
  std::map<std::string, const msgpack::object*> fields_;
};

msgpack::object_handle unpack_whole(const char* data, size_t size, const std::string& source,
                                    const std::string& what) {
  size_t offset = 0;
  msgpack::object_handle oh;
  try {
    oh = msgpack::unpack(data, size, offset);
  } catch (const msgpack::insufficient_bytes&) {
    throw Error(source + ": " + what + " is truncated");
  } catch (const std::exception& e) {
    throw Error(source + ": " + what + " is not valid msgpack (" + e.what() + ")");
  }
  if (offset != size)
    throw Error(source + ": " + what + " has " + std::to_string(size - offset) + " trailing bytes");
  return oh;
}

}  // namespace

Eigen::VectorXd Model::mean(double phi, const Eigen::VectorXd& style) const {
  Eigen::VectorXd y = Eigen::VectorXd::Zero(channel_count());
  for (int j = 0; j < style_count(); ++j) y += style(j) * bases[static_cast<size_t>(j)].mean(phi);
  return y;
}

Eigen::VectorXd Model::variance(double phi, const Eigen::VectorXd& style) const {
  double latent = 0.0;
  for (int j = 0; j < style_count(); ++j) latent += style(j) * style(j) * bases[static_cast<size_t>(j)].variance(phi);
  return r_deg2.array() + latent;
}

void Model::validate() const {
  const int D = channel_count(), J = style_count();
  auto bad = [](const std::string& m) { throw Error("model is inconsistent: " + m); };
  if (D == 0) bad("no channels");
  if (J == 0) bad("no style bases");
  if (!(rate_hz > 0)) bad("rate_hz must be positive");
  for (int j = 0; j < J; ++j) {
    const auto& b = bases[static_cast<size_t>(j)];
    if (b.channels() != D || b.phases() != phases)
      bad("basis " + std::to_string(j) + " is " + std::to_string(b.phases()) + " x " + std::to_string(b.channels()) +
          ", expected phases x channels = " + std::to_string(phases) + " x " + std::to_string(D));
  }
  if (mean_style.size() != J) bad("mean_style has " + std::to_string(mean_style.size()) + " entries, expected J = " + std::to_string(J));
  if (r_deg2.size() != D) bad("R has " + std::to_string(r_deg2.size()) + " entries, expected D = " + std::to_string(D));
  for (const auto& t : training)
    if (t.style.size() != J) bad("training style of " + t.trial + " has the wrong length");
  if (!(omega_min > 0) || omega_max < omega_min) bad("omega range must satisfy 0 < omega_min <= omega_max");
}

std::vector<std::uint8_t> encode_model(const Model& m) {
  m.validate();
  msgpack::sbuffer payload;
  Packer pk(payload);
  pk.pack_map(13);
  field(pk, "producer", m.producer);
  field(pk, "channels", m.channels);
  field(pk, "rate_hz", m.rate_hz);
  field(pk, "phases", static_cast<int64_t>(m.phases));
  field(pk, "styles", static_cast<int64_t>(m.style_count()));
  pk.pack(std::string("bases"));
  pk.pack_array(static_cast<uint32_t>(m.bases.size()));
  for (const auto& b : m.bases) {
    pk.pack_map(2);
    pk.pack(std::string("hyper"));
    pack_hyper(pk, b.hyper());
    pk.pack(std::string("weights"));
    pack_matrix(pk, b.weights());
  }
  pk.pack(std::string("training"));
  pk.pack_array(static_cast<uint32_t>(m.training.size()));
  for (const auto& t : m.training) {
    pk.pack_map(5);
    field(pk, "trial", t.trial);
    field(pk, "period_s", t.period_s);
    field(pk, "phase_shift_rad", t.phase_shift);
    field(pk, "rmse_deg", t.rmse_deg);
    field(pk, "style", t.style);
  }
  field(pk, "mean_style", m.mean_style);
  field(pk, "singular_values", m.singular_values);
  field(pk, "q_omega", m.q_omega);
  field(pk, "q_phase", m.q_phase);
  field(pk, "r_deg2", m.r_deg2);
  field(pk, "omega_range", Eigen::VectorXd(Eigen::Vector2d(m.omega_min, m.omega_max)));

  msgpack::sbuffer file;
  Packer outer(file);
  outer.pack_map(4);
  field(outer, "magic", std::string(kMagic));
  field(outer, "format", static_cast<int64_t>(Model::kFormatVersion));
  field(outer, "crc32", static_cast<int64_t>(crc32_of(payload.data(), payload.size())));
  outer.pack(std::string("payload"));
  outer.pack_bin(static_cast<uint32_t>(payload.size()));
  outer.pack_bin_body(payload.data(), static_cast<uint32_t>(payload.size()));
  return {reinterpret_cast<const std::uint8_t*>(file.data()),
          reinterpret_cast<const std::uint8_t*>(file.data()) + file.size()};
}

Model decode_model(const std::vector<std::uint8_t>& bytes, const std::string& source) {
  const auto outer_handle = unpack_whole(reinterpret_cast<const char*>(bytes.data()), bytes.size(), source, "model file");
  if (outer_handle.get().type != msgpack::type::MAP)
    throw Error(source + ": not a phasecast model file (no header map)");
  const Fields outer(outer_handle.get(), source, "");
  const auto& magic = outer.get("magic");
  if (magic.type != msgpack::type::STR || std::string(magic.via.str.ptr, magic.via.str.size) != kMagic)
    throw Error(source + ": not a phasecast model file (wrong magic)");
  const int64_t format = outer.integer("format");
  if (format != Model::kFormatVersion)
    throw Error(source + ": model format version " + std::to_string(format) + " is not supported (this build reads version " +
                std::to_string(Model::kFormatVersion) + ")");
  const auto& payload = outer.get("payload");
  if (payload.type != msgpack::type::BIN) outer.fail("payload", "expected binary data");
  const uint32_t crc = crc32_of(payload.via.bin.ptr, payload.via.bin.size);
  if (static_cast<int64_t>(crc) != outer.integer("crc32"))
    throw Error(source + ": checksum mismatch (the file is corrupt)");

  const auto inner_handle = unpack_whole(payload.via.bin.ptr, payload.via.bin.size, source, "model payload");
  const Fields f(inner_handle.get(), source, "");
  Model m;
  m.crc32 = crc;
  m.producer = f.str("producer");
  m.channels = f.strings("channels");
  m.rate_hz = f.number("rate_hz");
  m.phases = static_cast<int>(f.integer("phases"));
  const int64_t J = f.integer("styles");
  const auto& bases = f.array("bases");
  if (static_cast<int64_t>(bases.size) != J) f.fail("bases", "has " + std::to_string(bases.size) + " entries, expected styles = " + std::to_string(J));
  for (uint32_t j = 0; j < bases.size; ++j) {
    const Fields b(bases.ptr[j], source, "bases[" + std::to_string(j) + "]");
    try {
      m.bases.push_back(PhaseGp::from_weights(b.hyper("hyper"), b.matrix("weights")));
    } catch (const Error& e) {
      b.fail("", e.what());
    }
  }
  const auto& training = f.array("training");
  for (uint32_t s = 0; s < training.size; ++s) {
    const Fields t(training.ptr[s], source, "training[" + std::to_string(s) + "]");
    m.training.push_back(TrainingStyle{t.str("trial"), t.number("period_s"), t.number("phase_shift_rad"),
                                       t.number("rmse_deg"), t.vector("style")});
  }
  m.mean_style = f.vector("mean_style");
  m.singular_values = f.vector("singular_values");
  m.q_omega = f.number("q_omega");
  m.q_phase = f.number("q_phase");
  m.r_deg2 = f.vector("r_deg2");
  const Eigen::VectorXd range = f.vector("omega_range");
  if (range.size() != 2) f.fail("omega_range", "expected [min, max]");
  m.omega_min = range(0);
  m.omega_max = range(1);
  try {
    m.validate();
  } catch (const Error& e) {
    throw Error(source + ": " + e.what());
  }
  return m;
}

void save_model(const Model& model, const std::filesystem::path& path) {
  const auto bytes = encode_model(model);
  // Write beside the target, then rename: a reader never sees a half-written model.
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error(tmp.string() + ": cannot open for writing");
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    if (!out) throw Error(tmp.string() + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw Error(path.string() + ": cannot rename " + tmp.string() + " into place: " + ec.message());
}

Model load_model(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open model file");
  std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return decode_model(bytes, path.string());
}

}  // namespace phasecast
