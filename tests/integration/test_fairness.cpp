// One client's burst must not delay the other streams: a flood of new stream ids, and a
// flood of 1 MiB payloads, against a 60 Hz stream that was there first.
#include <fmt/format.h>

#include <atomic>
#include <cstdio>
#include <msgpack.hpp>
#include <thread>

#include "daemon_fixture.h"

namespace phasecast::test::fairness_test {  // its own, so that a unity build of the tests sees no clash
namespace {

using Clock = std::chrono::steady_clock;

/// A 1 MiB pose payload for stream `id`: a map whose q is about a million small ints.
std::vector<std::uint8_t> huge_payload(const std::string& id) {
  msgpack::sbuffer buf;
  msgpack::packer<msgpack::sbuffer> pk(buf);
  pk.pack_map(5);
  pk.pack("v"), pk.pack(1), pk.pack("stream"), pk.pack(id), pk.pack("seq"), pk.pack(0), pk.pack("t"),
      pk.pack_double(0.0), pk.pack("q");
  const std::uint32_t n = (1u << 20) - 64;
  pk.pack_array(n);
  for (std::uint32_t i = 0; i < n; ++i) pk.pack(static_cast<int>(i % 100));
  return {reinterpret_cast<const std::uint8_t*>(buf.data()), reinterpret_cast<const std::uint8_t*>(buf.data()) + buf.size()};
}

/// The costliest pose payload the decoder still unpacks for stream `id`: 16 keys, each
/// extra one an array of kMaxPoseValues ints (about 6 ms to unpack, 0.6 MB).
std::vector<std::uint8_t> costly_payload(const std::string& id) {
  msgpack::sbuffer buf;
  msgpack::packer<msgpack::sbuffer> pk(buf);
  pk.pack_map(16);
  pk.pack("v"), pk.pack(1), pk.pack("stream"), pk.pack(id), pk.pack("seq"), pk.pack(0), pk.pack("t"),
      pk.pack_double(0.0);
  for (int k = 0; k < 12; ++k) {
    pk.pack(k == 0 ? std::string("q") : fmt::format("junk{}", k));
    pk.pack_array(static_cast<std::uint32_t>(proto::kMaxPoseValues));
    for (std::size_t i = 0; i < proto::kMaxPoseValues; ++i) pk.pack(static_cast<int>(i % 100));
  }
  return {reinterpret_cast<const std::uint8_t*>(buf.data()), reinterpret_cast<const std::uint8_t*>(buf.data()) + buf.size()};
}

/// The worst lateness (send to forecast) of a 60 Hz stream over `seconds`, while `attack`
/// runs on its own socket from 1 s in; and how many of its frames got no forecast.
struct Lateness {
  double worst_s = 0.0;
  int missing = 0;
  double status_s = 0.0;  // the slowest status reply during the attack
};
Lateness during(DaemonProcess& d, double seconds, const std::function<void(zmq::socket_t&)>& attack) {
  auto sub = d.subscriber({"forecast/good"});
  auto pub = d.publisher();
  zmq::socket_t evil = client::connect_pose_publisher(d.ctx, d.pose, 20s, {}, nullptr, 0);  // unbounded: all of it goes
  const int frames = static_cast<int>(seconds * 60);
  std::vector<Clock::time_point> sent(static_cast<std::size_t>(frames));
  std::atomic<int> sent_count{0};
  const auto start = Clock::now();
  std::thread source([&] {
    for (int i = 0; i < frames; ++i) {
      std::this_thread::sleep_until(start + std::chrono::microseconds(i * 16667));
      sent[static_cast<std::size_t>(i)] = Clock::now();
      sent_count.store(i + 1, std::memory_order_release);
      client::send_message(pub, proto::pose_topic("good"), proto::encode_pose(model_frame("good", i)));
    }
  });
  Lateness out;
  std::thread attacker([&] {
    std::this_thread::sleep_until(start + 1s);
    attack(evil);
  });
  std::thread prober([&] {  // control stays answerable
    std::this_thread::sleep_until(start + 1s);
    while (Clock::now() < start + std::chrono::duration<double>(seconds)) {
      const auto t0 = Clock::now();
      if (!d.request({"status", std::nullopt, std::nullopt}, 10s)) out.status_s = 99.0;
      out.status_s = std::max(out.status_s, std::chrono::duration<double>(Clock::now() - t0).count());
      std::this_thread::sleep_for(200ms);
    }
  });
  std::vector<bool> got(static_cast<std::size_t>(frames), false);
  int received = 0;
  const auto end = start + std::chrono::duration<double>(seconds + 3.0);  // 3 s for the last to come
  while (Clock::now() < end && received < frames) {
    auto m = DaemonProcess::receive(sub, 100ms);
    if (!m || m->topic != "forecast/good") continue;
    const auto f = std::get<proto::ForecastMessage>(proto::decode_forecast(m->topic, m->payload));
    const auto i = static_cast<std::size_t>(f.seq);
    if (i >= got.size() || static_cast<int>(i) >= sent_count.load(std::memory_order_acquire) || got[i]) continue;
    got[i] = true;
    ++received;
    out.worst_s = std::max(out.worst_s, std::chrono::duration<double>(Clock::now() - sent[i]).count());
  }
  source.join();
  attacker.join();
  prober.join();
  for (bool g : got) out.missing += !g;
  std::printf("[ lateness ] worst %.1f ms, %d of %d frames without a forecast, slowest status %.1f ms\n",
              1e3 * out.worst_s, out.missing, frames, 1e3 * out.status_s);
  return out;
}

// The bound asserted is loose (the suite runs under ASan on a loaded 2-core machine);
// before the fix these bursts delayed the stream by 3.5-18 s. The Release figure is in
// the README (phasecast loadgen --burst).
constexpr double kBoundS = 0.5;

/// The stream that was there first got every forecast, within the bound, and control answered.
void expect_unharmed(DaemonProcess& d, const Lateness& l) {
  EXPECT_LT(l.worst_s, kBoundS) << "missing " << l.missing;
  EXPECT_EQ(l.missing, 0);
  EXPECT_LT(l.status_s, 1.0);
  EXPECT_TRUE(d.process().running());
}

TEST(Fairness, AFloodOfNewStreamIdsDoesNotDelayAStreamThatWasThereFirst) {
  TempDir dir;
  DaemonProcess d(dir);
  const Lateness l = during(d, 4.0, [](zmq::socket_t& evil) {
    proto::PoseFrame f = model_frame("x", 0);
    for (int i = 0; i < 20000; ++i) {
      f.stream = fmt::format("burst-{}", i);
      client::send_pose(evil, f);
    }
  });
  expect_unharmed(d, l);
}

// A stall of the whole daemon (a host that took its cores away for 0.2 s) piles up about
// 12 frames of the stream in one read: they keep the fast lane, and are not shed behind a
// flood of new streams waiting in the slow one.
TEST(Fairness, AStreamThatWasThereFirstLosesNoFrameWhenTheDaemonStallsDuringAFlood) {
  TempDir dir;
  DaemonProcess d(dir);
  double stalled_s = 0.0;
  const Lateness l = during(d, 4.0, [&](zmq::socket_t& evil) {
    proto::PoseFrame f = model_frame("x", 0);
    auto flood = [&](int from, int to) {
      for (int i = from; i < to; ++i) {
        f.stream = fmt::format("burst-{}", i);
        client::send_pose(evil, f);
      }
    };
    flood(0, 2000);
    const auto stop = Clock::now();
    d.process().signal(SIGSTOP);
    flood(2000, 12000);  // queued in ZeroMQ meanwhile
    std::this_thread::sleep_until(stop + 200ms);
    d.process().signal(SIGCONT);
    stalled_s = std::chrono::duration<double>(Clock::now() - stop).count();
    flood(12000, 20000);
  });
  std::printf("[ stall    ] %.0f ms\n", 1e3 * stalled_s);
  EXPECT_EQ(l.missing, 0);
  EXPECT_LT(l.worst_s, kBoundS + stalled_s);
  EXPECT_TRUE(d.process().running());
}

TEST(Fairness, AFloodOfOneMebibytePayloadsDoesNotDelayAStreamThatWasThereFirst) {
  TempDir dir;
  DaemonProcess d(dir);
  const Lateness l = during(d, 4.0, [](zmq::socket_t& evil) {
    for (int i = 0; i < 300; ++i) {
      const std::string id = fmt::format("flood-{}", i % 7);
      client::send_message(evil, proto::pose_topic(id), huge_payload(id));
    }
  });
  expect_unharmed(d, l);
}

TEST(Fairness, AFloodOfTheCostliestPayloadsAFrameMayBeIsServedAfterTheStreamsThatWereThereFirst) {
  TempDir dir;
  DaemonProcess d(dir);
  const auto payload = costly_payload("costly");
  const Lateness l = during(d, 4.0, [&](zmq::socket_t& evil) {
    for (int i = 0; i < 1000; ++i) client::send_message(evil, proto::pose_topic("costly"), payload);
  });
  expect_unharmed(d, l);
}

}  // namespace
}  // namespace phasecast::test::fairness_test
