/// @file
/// Constants shared by the engine.
#pragma once

#include <numbers>

namespace phasecast {

/// One turn of the phase, rad.
inline constexpr double kTwoPi = 2.0 * std::numbers::pi;
/// Radians per degree, and degrees per radian.
inline constexpr double kRadPerDeg = std::numbers::pi / 180.0;
inline constexpr double kDegPerRad = 180.0 / std::numbers::pi;

/// The frame rate the estimator's histories are sized for, frames per second: a stream
/// faster than this keeps the same number of frames, so they reach a shorter past.
inline constexpr double kHistoryRateHz = 120.0;

}  // namespace phasecast
