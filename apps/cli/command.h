// Subcommand registry. Each cmd_<name>.cpp defines a setup function that adds its subcommand
// to the app and registers it with DANCEFORMER_COMMAND; main() calls them in name order.
// A command's callback throws df::Error on failure; main maps it to the exit code.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace df::cli {

using CommandSetup = std::function<void(CLI::App& app)>;

struct CommandRegistration {
  std::string name;
  CommandSetup setup;
};

std::vector<CommandRegistration>& command_registry();
bool register_command(std::string name, CommandSetup setup);

}  // namespace df::cli

#define DANCEFORMER_COMMAND(name, fn) \
  static const bool df_command_registered_##fn = ::df::cli::register_command(name, fn)
