// What `phasecast view` sends a browser (view_state.h): the streams' latest states as JSON,
// and the latest-only sending that keeps a slow browser from falling behind.
#include <gtest/gtest.h>

#include <limits>

#include <nlohmann/json.hpp>

#include "view_state.h"

namespace phasecast::cli::view_state_test {
namespace {

using nlohmann::json;

/// Three joints in a chain; a forecast of n steps 0.1 s apart whose root walks along x at
/// 1.2 m/s and whose joint j sits j metres above the root, its std 0.01 (j + 1) per axis.
ViewSkeleton chain() { return {{"root", "knee", "foot"}, {-1, 0, 1}, 1}; }

proto::ForecastMessage walking(const std::string& stream, std::uint64_t seq, int n = 5) {
  proto::ForecastMessage m;
  m.stream = stream;
  m.seq = seq;
  m.t = 0.1 * static_cast<double>(seq);
  m.dt = 0.1;
  m.n = n;
  m.d = 1;
  m.p = 3;
  m.status = "tracking";
  m.omega = 2 * 3.14159265358979;  // a 1 s cycle
  m.style = {1.0, -0.5};
  m.observed = {10.0};
  for (int k = 1; k <= n; ++k) {
    const float x = static_cast<float>(1.2 * (m.t + k * m.dt));
    m.mean.push_back(10.0f);
    m.std.push_back(1.0f);
    m.root_position.insert(m.root_position.end(), {x, 0.9f, 0.0f});
    for (int j = 0; j < 3; ++j) {
      m.position.insert(m.position.end(), {x, 0.9f + static_cast<float>(j), 0.0f});
      const float sd = 0.01f * static_cast<float>(j + 1);
      m.position_std.insert(m.position_std.end(), {sd, sd, sd});
    }
  }
  return m;
}

TEST(ViewState, AStreamsStateHoldsItsSkeletonNowItsGhostsToTheHorizonAndItsPath) {
  ViewState view(chain());
  view.on_forecast(walking("walker", 10), 1.0);
  const json state = json::parse(view.state_message(1766000000123));
  EXPECT_EQ(state["built_ms"], 1766000000123) << "what the page measures its lag against";
  ASSERT_EQ(state["streams"].size(), 1u);
  const json& s = state["streams"][0];
  EXPECT_EQ(s["stream"], "walker");
  EXPECT_EQ(s["status"], "tracking");
  EXPECT_NEAR(s["period_s"].get<double>(), 1.0, 1e-3);
  EXPECT_NEAR(s["speed_m_s"].get<double>(), 1.2, 1e-3);
  EXPECT_EQ(s["now_mm"].size(), 9u) << "step 1's three joints";
  EXPECT_EQ(s["now_mm"][0], 1320) << "1.2 m/s for 1.1 s, in whole millimetres";
  ASSERT_EQ(s["ghosts"].size(), 5u);
  EXPECT_EQ(s["ghosts"].back()["step"], 5) << "the horizon last";
  EXPECT_EQ(s["ghosts"].back()["p_mm"][7], 2900) << "the foot 2 m above the root";
  EXPECT_EQ(s["sd_mm"][8], 30) << "the foot's std at the horizon";
  EXPECT_EQ(s["path_mm"].size(), 15u);
  EXPECT_TRUE(s["error_deg"].is_null()) << "no forecast has come due yet";
  const json skeleton = json::parse(view.skeleton_message());
  EXPECT_EQ(skeleton["parents"], json::array({-1, 0, 1}));
}

TEST(ViewState, TheErrorOfEachForecastComeDueIsKeptForTheLastTenSeconds) {
  ViewState view(chain(), 10.0);
  // 30 steps of 1/60 s: the forecast of frame i comes due at frame i + 30.
  for (std::uint64_t i = 0; i < 1000; ++i) {
    proto::ForecastMessage m = walking("walker", i, 30);
    m.t = static_cast<double>(i) / 60.0;
    m.dt = 1.0 / 60.0;
    m.observed = {10.0 + static_cast<double>(i % 60)};  // a sawtooth the flat forecast misses
    view.on_forecast(m, m.t);
  }
  const json s = json::parse(view.state_message())["streams"][0];
  ASSERT_FALSE(s["error_deg"].is_null());
  const json& history = s["history"];
  EXPECT_GE(history.size(), 95u);
  EXPECT_LE(history.size(), 110u) << "10 s at a point about every 0.1 s";
  for (std::size_t i = 1; i + 1 < history.size(); ++i)
    EXPECT_NEAR(history[i - 1][0].get<double>() - history[i][0].get<double>(), 0.1, 0.02) << "point " << i;
  EXPECT_LE(history.front()[0].get<double>(), 10.0) << "ages within the window";
  EXPECT_EQ(history.back()[0].get<double>(), 0.0) << "the newest just came due";
  EXPECT_FALSE(json::parse(view.state_message())["streams"][0].contains("history")) << "sent; no point since";
}

TEST(ViewState, AStreamTheDaemonNoLongerHoldsLeavesTheView) {
  ViewState view(chain());
  view.on_forecast(walking("a", 1), 0.0);
  view.on_forecast(walking("b", 1), 0.0);
  const auto before = view.version();
  proto::DaemonStatus status;
  status.streams.resize(1);
  status.streams[0].stream = "b";
  view.on_status(status);
  EXPECT_GT(view.version(), before);
  const json state = json::parse(view.state_message());
  ASSERT_EQ(state["streams"].size(), 1u);
  EXPECT_EQ(state["streams"][0]["stream"], "b");
}

TEST(ViewState, AForecastWithoutPositionsIsSentWithEmptyBlocks) {
  ViewState view(chain());
  proto::ForecastMessage m = walking("angles", 1);
  m.p = 0;
  m.position.clear();
  m.position_std.clear();
  m.root_position.clear();
  view.on_forecast(m, 0.0);
  const json s = json::parse(view.state_message())["streams"][0];
  EXPECT_TRUE(s["now_mm"].empty());
  EXPECT_TRUE(s["ghosts"].empty());
  EXPECT_TRUE(s["sd_mm"].empty());
  EXPECT_TRUE(s["path_mm"].empty());
  EXPECT_EQ(s["speed_m_s"], 0.0);
}

TEST(ViewState, AStateIsValidJsonWhateverItsStreamIdsAndNumbers) {
  ViewState view(chain());
  proto::ForecastMessage m = walking("a \"quoted\" \\ id\n\xff", 1);  // a quote, a backslash, a newline, bad UTF-8
  m.position[0] = std::numeric_limits<float>::quiet_NaN();
  m.position[1] = std::numeric_limits<float>::infinity();
  m.style[0] = std::numeric_limits<double>::infinity();
  view.on_forecast(m, 0.0);
  view.on_forecast(walking("b", 1), 0.0);
  const json state = json::parse(view.state_message());  // throws on invalid JSON
  ASSERT_EQ(state["streams"].size(), 2u);
  const json& s = state["streams"][0];
  EXPECT_EQ(s["stream"].get<std::string>().substr(0, 15), "a \"quoted\" \\ id");
  EXPECT_EQ(s["now_mm"][0], 0) << "a non-finite position is drawn at 0, not sent as text JSON lacks";
  EXPECT_EQ(s["now_mm"][1], 0);
  EXPECT_TRUE(s["style"][0].is_null());
  EXPECT_EQ(state["streams"][1]["stream"], "b");
}

TEST(LatestOnly, ABrowserGetsEachNewerStateOnceAndADropWhileItIsBehind) {
  LatestOnly browser(1000);
  EXPECT_TRUE(browser.ready(1, 0));
  EXPECT_FALSE(browser.ready(1, 0)) << "it has that one";
  EXPECT_FALSE(browser.ready(3, 5000)) << "behind: 5000 bytes unsent";
  EXPECT_FALSE(browser.ready(4, 5000));
  EXPECT_EQ(browser.dropped(), 2u);
  EXPECT_TRUE(browser.ready(5, 10)) << "caught up: the newest, not the ones it missed";
  EXPECT_EQ(browser.sent(), 2u);
  EXPECT_FALSE(browser.ready(5, 0));
}

TEST(TickSchedule, KeepsItsPeriodWhateverEachTickTakesAndSkipsTicksItMissed) {
  using namespace std::chrono_literals;
  const auto start = TickSchedule::Clock::time_point{} + 1s;
  const std::chrono::microseconds period(16'667);
  TickSchedule ticks(period, start);
  EXPECT_EQ(ticks.wait_ms(start), 17) << "16.667 ms rounded up";
  // 60 ticks, each run 3 ms after its deadline: still 60 deadlines a second, not 60 / 1.02 s.
  auto due = start + period;
  for (int i = 0; i < 60; ++i) due = ticks.next(due + 3ms);
  EXPECT_EQ(due, start + 61 * period);
  EXPECT_EQ(ticks.wait_ms(due - 5ms), 5);
  EXPECT_EQ(ticks.wait_ms(due + 1ms), 0) << "late: at once";
  // A stall of 100 ms: the next deadline is now, not six ticks in a burst.
  const auto stalled = due + 100ms;
  EXPECT_EQ(ticks.next(stalled), stalled);
  EXPECT_EQ(ticks.next(stalled + 1ms), stalled + period) << "and the period from there";
}

}  // namespace
}  // namespace phasecast::cli::view_state_test
