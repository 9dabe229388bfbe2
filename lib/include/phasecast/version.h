/// @file
/// The version of this build.
#pragma once

namespace phasecast {

/// Version string of this build ("0.1.0"): the CMake project's version.
const char* version();

}  // namespace phasecast
