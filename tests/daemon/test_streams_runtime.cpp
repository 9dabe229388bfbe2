// Run-time property of the daemon's hot path: after a stream's first frames, handling a
// pose message (decode, checks, estimator update and forecast, encode) allocates
// nothing but the two parse stacks msgpack-cxx's unpack makes on every call.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <msgpack.hpp>
#include <numbers>

#include "config.h"
#include "malloc_counting.h"
#include "streams.h"

namespace phasecast::daemon {
namespace {

using test::allocations;

/// Two streams of 255 frames through one table on `config`; stream 0 sends its root when
/// `with_root`. After 150 frames each, no allocation beyond msgpack's unpack.
void expect_only_unpack_allocations(const DaemonConfig& config, bool with_root) {
  ASSERT_TRUE(test::counting_works());
  const auto path = std::filesystem::path(PHASECAST_SOURCE_DIR) / "config" / "default.pcm";
  const auto model = ServingModel::load(path, config);
  StreamTable table(model, config);
  const Model& m = *model->model;
  // Two streams on one table (so one decoder), ids longer than a short-string buffer,
  // one of them sending channel names, some frames with a channel missing.
  const std::string ids[2] = {"a-stream-id-longer-than-sso-0", "a-stream-id-longer-than-sso-1"};
  std::vector<std::vector<std::uint8_t>> payloads[2];
  std::string topics[2];
  for (int s = 0; s < 2; ++s) {
    topics[s] = proto::pose_topic(ids[s]);
    for (int i = 0; i < 255; ++i) {
      proto::PoseFrame f;
      f.stream = ids[s];
      f.seq = static_cast<std::uint64_t>(i);
      f.t = i / m.rate_hz;
      const Eigen::VectorXd y =
          m.mean(std::fmod(2 * std::numbers::pi * f.t, 2 * std::numbers::pi), m.mean_style);
      f.q.assign(y.data(), y.data() + y.size());
      if (i % 7 == 3) f.q[5] = std::numeric_limits<double>::quiet_NaN();
      if (s == 1) f.channels = m.channels;
      if (s == 0 && with_root) f.root = proto::RootWire{{0.0, 0.95, 1.3 * f.t}, {0.0, 0.0, 0.0, 1.0}};
      payloads[s].push_back(proto::encode_pose(f));
    }
  }
  std::string topic_out;
  std::vector<std::uint8_t> payload_out;
  auto handle = [&](int s, int i) {
    const Outcome o = table.handle(topics[s], payloads[s][static_cast<std::size_t>(i)], 2,
                                   Clock::now(), topic_out, payload_out);
    ASSERT_TRUE(o.published) << o.detail;
  };
  // Warm-up: the streams are created, and past seq 127 a forecast is one byte longer
  // (msgpack's int encoding), which grows the output buffer once (and again at 256).
  for (int i = 0; i < 150; ++i)
    for (int s = 0; s < 2; ++s) handle(s, i);

  // What unpacking those messages costs by itself (a reused zone, as the decoder has).
  msgpack::zone zone;
  long unpack_allocations = 0;
  for (int i = 150; i < 255; ++i)
    for (int s = 0; s < 2; ++s) {
      const auto& p = payloads[s][static_cast<std::size_t>(i)];
      std::size_t offset = 0;
      bool referenced = false;
      zone.clear();
      const long before = allocations();
      (void)msgpack::unpack(zone, reinterpret_cast<const char*>(p.data()), p.size(), offset,
                            referenced);
      unpack_allocations += allocations() - before;
    }

  const long before = allocations();
  for (int i = 150; i < 255; ++i)
    for (int s = 0; s < 2; ++s) handle(s, i);
  EXPECT_EQ(allocations() - before, unpack_allocations)
      << "heap allocations in 210 handled frames, beyond msgpack's own " << unpack_allocations;
  EXPECT_LE(unpack_allocations, 2 * 210) << "msgpack-cxx: two parse stacks per unpack";
  EXPECT_EQ(table.size(), 2u);
}

TEST(StreamTableRuntime, HandlingAFrameAllocatesOnlyWhatMsgpackUnpackDoes) {
  expect_only_unpack_allocations(DaemonConfig{}, false);
}

TEST(StreamTableRuntime, SoDoesAFrameWithItsRootForecastInMetres) {
  DaemonConfig config;
  config.outputs = {"angles", "root", "positions", "positions_std"};
  expect_only_unpack_allocations(config, true);
}

}  // namespace
}  // namespace phasecast::daemon
