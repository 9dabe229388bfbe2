// Google Benchmark: decoding the daemon's forecasts, as a subscriber does for every one
// (the view, the C++ client, listen). Run a Release build: build/tests/bench/phasecast_bench
#include <benchmark/benchmark.h>

#include "phasecast/proto/messages.h"

namespace {

using namespace phasecast;

/// A forecast of `steps` steps with every output, shaped as the shipped model's (56
/// channels, 38 joints, 4 styles): 53 KB at 30 steps, 9 KB at 5.
proto::ForecastMessage every_output(int steps) {
  constexpr int kChannels = 56, kJoints = 38;
  proto::ForecastMessage m;
  m.stream = "walker";
  m.seq = 1234, m.t = 20.5, m.dt = 0.5 / steps, m.n = steps, m.d = kChannels, m.p = kJoints;
  m.phase = 1.0, m.omega = 7.0, m.status = "tracking";
  m.style = {0.7, 0.2, 0.05, 0.05};
  m.observed.assign(kChannels, 12.5);
  const auto n = static_cast<std::size_t>(steps);
  m.mean.assign(n * kChannels, 10.25f), m.std.assign(n * kChannels, 1.5f);
  m.root_position.assign(3 * n, 0.9f), m.root_position_std.assign(3 * n, 0.02f);
  m.root_heading.assign(n, 0.3f), m.root_heading_std.assign(n, 0.01f);
  m.position.assign(n * kJoints * 3, 0.45f), m.position_std.assign(n * kJoints * 3, 0.03f);
  m.position_now.assign(kJoints * 3, 0.4f);
  return m;
}

/// proto::decode_forecast of one forecast, as a subscriber does for every one.
void BM_DecodeForecast(benchmark::State& state) {
  const auto payload = proto::encode_forecast(every_output(static_cast<int>(state.range(0))));
  const std::string topic = proto::forecast_topic("walker");
  for (auto _ : state) {
    auto decoded = proto::decode_forecast(topic, payload);
    if (std::holds_alternative<proto::Rejection>(decoded)) state.SkipWithError("rejected");
    benchmark::DoNotOptimize(decoded);
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * payload.size()));
  state.SetLabel(std::to_string(payload.size()) + " bytes");
}
BENCHMARK(BM_DecodeForecast)->Arg(30)->Arg(5)->Unit(benchmark::kMicrosecond);

}  // namespace
