/// @file
/// Subcommands of the `phasecast` CLI. Each registers itself on the app and runs
/// through the callback; errors surface as phasecast::Error with a message for the user.
#pragma once

#include <CLI/CLI.hpp>

namespace phasecast::cli {

void add_train(CLI::App& app);
void add_inspect(CLI::App& app);
void add_eval(CLI::App& app);
void add_replay(CLI::App& app);
void add_listen(CLI::App& app);
void add_synth(CLI::App& app);
void add_loadgen(CLI::App& app);
void add_ctl(CLI::App& app);

}  // namespace phasecast::cli
