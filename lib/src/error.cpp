#include "phasecast/error.h"

namespace phasecast {

namespace {
std::string located(const std::string& file, int line, const std::string& message) {
  return line > 0 ? file + ":" + std::to_string(line) + ": " + message : file + ": " + message;
}
}  // namespace

ParseError::ParseError(std::string file, int line, const std::string& message)
    : Error(located(file, line, message)), file_(std::move(file)), line_(line), message_(message) {}

}  // namespace phasecast
