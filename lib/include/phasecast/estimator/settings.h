/// @file
/// Every setting of EstimatorConfig by name ("forgetting", "change.frames", ...), with its
/// one-line meaning: what a configuration file or a command line may set, and how it is
/// printed. The names are EstimatorConfig's field paths.
#pragma once

#include <string>
#include <variant>
#include <vector>

#include "phasecast/estimator.h"

namespace phasecast {

struct EstimatorSetting {
  using Access = std::variant<bool& (*)(EstimatorConfig&), int& (*)(EstimatorConfig&), double& (*)(EstimatorConfig&)>;
  const char* name;  ///< the field's path in EstimatorConfig
  const char* doc;   ///< what it does, with its unit
  Access field;

  bool is_bool() const { return field.index() == 0; }
  bool is_int() const { return field.index() == 1; }
  /// The setting's value in `config`, as TOML writes it ("true", "4", "0.95", "inf").
  std::string value_text(const EstimatorConfig& config) const;
};

/// All of them, in EstimatorConfig's order.
const std::vector<EstimatorSetting>& estimator_settings();
/// The setting called `name`, or nullptr.
const EstimatorSetting* find_estimator_setting(const std::string& name);

}  // namespace phasecast
