#include "phasecast/version.h"

namespace phasecast {

const char* version() { return PHASECAST_VERSION; }

}  // namespace phasecast
