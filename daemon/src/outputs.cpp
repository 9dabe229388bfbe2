#include "outputs.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "phasecast/error.h"

namespace phasecast::daemon {

Outputs Outputs::resolve(const DaemonConfig& config, const Model& model, int horizon_steps, double model_dt_s,
                         const std::string& source) {
  Outputs o;
  o.angles = config.outputs_has("angles");
  o.root = config.outputs_has("root");
  o.positions = config.outputs_has("positions");
  o.positions_std = config.outputs_has("positions_std");
  if (const std::string why = BodyForecaster::unavailable_because(model); !why.empty() && o.any_3d()) {
    spdlog::warn("{}: forecasts carry no root or positions: {}", source, why);
    o.root = o.positions = o.positions_std = false;
  }
  o.steps = config.steps > 0 ? config.steps : horizon_steps;
  if (horizon_steps % o.steps != 0)
    throw Error(fmt::format("{}: forecast.steps = {} does not divide the horizon's {} frames at {:g} Hz", source,
                            config.steps, horizon_steps, 1.0 / model_dt_s));
  o.dt_s = model_dt_s * (horizon_steps / o.steps);
  return o;
}

std::size_t Outputs::largest_forecast_bytes(int channels, int styles, std::size_t joints) const {
  const auto n = static_cast<std::size_t>(steps);
  const auto D = angles ? static_cast<std::size_t>(channels) : std::size_t{0};
  const std::vector<float> cells(D * n, 0.0f), root3(root ? 3 * n : 0, 0.0f), root1(root ? n : 0, 0.0f);
  const std::vector<float> xyz(3 * n * joints, 0.0f), now(3 * joints, 0.0f);
  const std::vector<double> style(static_cast<std::size_t>(styles), 0.0), q(D, 0.0);
  const std::string id(64, 's');  // the view holds a string_view: the id must outlive it
  proto::ForecastView v{id, 0, 0.0, dt_s, steps, static_cast<int>(D), cells, cells, 0.0, 0.0,
                        style, "tracking", q, root3, root3, root1, root1, static_cast<int>(joints),
                        positions ? std::span<const float>(xyz) : std::span<const float>(),
                        positions_std ? std::span<const float>(xyz) : std::span<const float>(), {},
                        positions ? std::span<const float>(now) : std::span<const float>()};
  std::vector<std::uint8_t> encoded;
  proto::encode_forecast(v, encoded);
  return encoded.size();
}

void BodyBuffers::copy_root(int up) {
  const auto N = root.heading_rad.size();
  root_position = root.position_m.cast<float>();
  root_position_std.resize(3, N);
  for (Eigen::Index k = 0; k < N; ++k) {
    root_position_std.col(k).setConstant(static_cast<float>(root.position_sd_m(k)));
    root_position_std(up, k) = static_cast<float>(root.height_sd_m(k));
  }
  root_heading = root.heading_rad.cast<float>();
  root_heading_std = root.heading_sd_rad.cast<float>();
}

namespace {
std::span<const float> span_of(const Eigen::MatrixXf& m) { return {m.data(), static_cast<std::size_t>(m.size())}; }
std::span<const float> span_of(const Eigen::VectorXf& v) { return {v.data(), static_cast<std::size_t>(v.size())}; }
}  // namespace

void add_3d(const Outputs& outputs, const BodyBuffers& b, proto::ForecastView& view) {
  if (outputs.root) {
    view.root_position = span_of(b.root_position);
    view.root_position_std = span_of(b.root_position_std);
    view.root_heading = span_of(b.root_heading);
    view.root_heading_std = span_of(b.root_heading_std);
  }
  if (outputs.positions || outputs.positions_std) view.p = static_cast<int>(b.body.position_m.rows() / 3);
  if (outputs.positions) view.position = span_of(b.body.position_m), view.position_now = {b.body.now_m.data(), static_cast<std::size_t>(b.body.now_m.size())};
  if (outputs.positions_std) view.position_std = span_of(b.body.position_sd_m);
}

}  // namespace phasecast::daemon
