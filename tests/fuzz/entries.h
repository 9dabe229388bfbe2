/// @file
/// The fuzz targets' entry points: each takes any bytes and must neither crash, leak nor
/// hit undefined behaviour. A libFuzzer binary calls one (fuzz_main.cpp); the normal
/// suite replays the seeds and every recorded regression input through all of them
/// (test_fuzz_inputs.cpp), so what the fuzzer once found stays fixed.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace phasecast::fuzz {

void pose(const std::uint8_t* data, std::size_t size);     ///< the pose decoder, topic from the first bytes
void control(const std::uint8_t* data, std::size_t size);  ///< control requests, replies and status
void model(const std::uint8_t* data, std::size_t size);    ///< the model file decoder
void mocap(const std::uint8_t* data, std::size_t size);    ///< the ASF and BVH parsers, then AMC on a fixed skeleton
void config(const std::uint8_t* data, std::size_t size);   ///< the daemon's TOML configuration, and a CURVE certificate
void frame(const std::uint8_t* data, std::size_t size);    ///< the daemon's per-frame path on the shipped model

struct Target {
  std::string_view name;
  void (*run)(const std::uint8_t*, std::size_t);
};
inline constexpr Target kTargets[] = {{"pose", pose},   {"control", control}, {"model", model},
                                      {"mocap", mocap}, {"config", config},   {"frame", frame}};

}  // namespace phasecast::fuzz
