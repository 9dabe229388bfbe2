#include "load.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace phasecast::cli {

std::optional<std::uint64_t> quick_seq(const std::uint8_t* p, std::size_t n) {
  const std::size_t limit = std::min<std::size_t>(n, 128);
  for (std::size_t i = 0; i + 5 < limit; ++i) {
    if (p[i] != 0xa3 || p[i + 1] != 's' || p[i + 2] != 'e' || p[i + 3] != 'q') continue;
    const std::uint8_t* v = p + i + 4;
    const std::size_t left = n - (i + 4);
    auto be = [&](int bytes) -> std::optional<std::uint64_t> {
      if (left < static_cast<std::size_t>(bytes) + 1) return std::nullopt;
      std::uint64_t x = 0;
      for (int b = 1; b <= bytes; ++b) x = (x << 8) | v[b];
      return x;
    };
    if (v[0] <= 0x7f) return v[0];
    if (v[0] == 0xcc) return be(1);
    if (v[0] == 0xcd) return be(2);
    if (v[0] == 0xce) return be(4);
    if (v[0] == 0xcf) return be(8);
    return std::nullopt;
  }
  return std::nullopt;
}

std::optional<int> stream_index(std::string_view topic, std::string_view prefix) {
  if (!topic.starts_with(prefix)) return std::nullopt;
  int i = 0;
  for (char c : topic.substr(prefix.size())) {
    if (c < '0' || c > '9') return std::nullopt;
    i = i * 10 + (c - '0');
  }
  return i;
}


std::vector<std::vector<double>> walk_cycle(const Model& model) {
  const int T = static_cast<int>(std::lround(model.rate_hz));
  std::vector<std::vector<double>> cycle;
  for (int i = 0; i < T; ++i) {
    const Eigen::VectorXd y = model.mean(2 * std::numbers::pi * i / T, model.mean_style);
    cycle.emplace_back(y.data(), y.data() + y.size());
  }
  return cycle;
}

}  // namespace phasecast::cli
