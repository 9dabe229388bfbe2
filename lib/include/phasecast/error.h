/// @file
/// Errors as values a user can act on: what went wrong, and where (file, line).
#pragma once

#include <stdexcept>
#include <string>

namespace phasecast {

/// Base of every error the engine reports. `what()` is a complete sentence
/// suitable for a log line or a CLI message.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Malformed input text. `what()` reads "FILE:LINE: MESSAGE" (LINE is 1-based,
/// 0 when the problem concerns the whole file, e.g. a missing section).
class ParseError : public Error {
 public:
  ParseError(std::string file, int line, const std::string& message);
  const std::string& file() const noexcept { return file_; }
  int line() const noexcept { return line_; }
  /// The message without the location prefix.
  const std::string& message() const noexcept { return message_; }

 private:
  std::string file_;
  int line_;
  std::string message_;
};

}  // namespace phasecast
