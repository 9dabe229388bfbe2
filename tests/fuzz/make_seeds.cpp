// Writes the binary seed inputs of the fuzz targets into DIR/<target>/: valid messages of
// every kind the protocol has, and the shipped model. The text seeds (TOML, ASF, AMC) are
// in tests/fuzz/corpus/. Usage: phasecast_fuzz_seeds DIR
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>

#include "phasecast/proto/messages.h"

namespace {

namespace fs = std::filesystem;
using phasecast::proto::PoseFrame;

void write(const fs::path& dir, const std::string& name, const std::vector<std::uint8_t>& bytes) {
  fs::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

std::vector<std::uint8_t> with_topic(const std::string& stream, std::vector<std::uint8_t> payload) {
  std::vector<std::uint8_t> out{static_cast<std::uint8_t>(stream.size())};
  out.insert(out.end(), stream.begin(), stream.end());
  out.insert(out.end(), payload.begin(), payload.end());
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: phasecast_fuzz_seeds DIR\n";
    return 2;
  }
  const fs::path out = argv[1];
  PoseFrame f;
  f.stream = "walker";
  f.seq = 7;
  f.t = 1.25;
  for (int d = 0; d < 56; ++d) f.q.push_back(d % 3 == 0 ? std::numeric_limits<double>::quiet_NaN() : d * 1.5);
  write(out / "pose", "plain", with_topic(f.stream, phasecast::proto::encode_pose(f)));
  write(out / "frame", "plain", phasecast::proto::encode_pose(f));
  f.channels = std::vector<std::string>(56, "rfemur.rx");
  write(out / "pose", "named", with_topic(f.stream, phasecast::proto::encode_pose(f)));
  std::vector<std::uint8_t> two = phasecast::proto::encode_pose(f);
  f.seq = 8, f.t = 1.27, f.channels.reset();
  two.push_back(0xc1);
  const auto next = phasecast::proto::encode_pose(f);
  two.insert(two.end(), next.begin(), next.end());
  write(out / "frame", "two", two);
  for (const auto& [name, req] : std::vector<std::pair<std::string, phasecast::proto::ControlRequest>>{
           {"status", {"status", std::nullopt, std::nullopt}},
           {"reset", {"reset", std::string("walker"), std::nullopt}},
           {"reload", {"reload", std::nullopt, std::string("new.pcm")}}})
    write(out / "control", name, phasecast::proto::encode_control(req));
  phasecast::proto::DaemonStatus st;
  st.model = "m.pcm";
  st.channels = {"a.rx", "b.ry"};
  st.dropped["oversized"] = 3;
  st.streams.push_back({"walker", 10, 9, 1, 10, 1.0, 0.1, "tracking", 1.0, 6.0, "", 0});
  write(out / "control", "status-reply", phasecast::proto::encode_status(st));
  phasecast::proto::ControlReply reply;
  reply.status = st;
  write(out / "control", "reply", phasecast::proto::encode_control_reply(reply));
  std::ifstream model(fs::path(PHASECAST_SOURCE_DIR) / "config" / "default.pcm", std::ios::binary);
  write(out / "model", "default.pcm",
        std::vector<std::uint8_t>((std::istreambuf_iterator<char>(model)), std::istreambuf_iterator<char>()));
  return 0;
}
