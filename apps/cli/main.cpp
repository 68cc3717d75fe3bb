// danceformer: music to 3D dance. One binary, one subcommand per job (docs/CLI.md).
#include <algorithm>
#include <cstdio>
#include <exception>

#include "base/error.h"
#include "command.h"
#include "version.h"

namespace df::cli {

std::vector<CommandRegistration>& command_registry() {
  static std::vector<CommandRegistration> r;
  return r;
}

bool register_command(std::string name, CommandSetup setup) {
  command_registry().push_back({std::move(name), std::move(setup)});
  return true;
}

}  // namespace df::cli

int main(int argc, char** argv) {
  CLI::App app{"danceformer " DANCEFORMER_VERSION
               ": music to 3D dance on the SMPL skeleton (DanceFormer, AAAI 2022)"};
  app.require_subcommand(1);
  bool show_version = false;
  app.add_flag("--version", show_version, "Print the version and exit");
  auto& reg = df::cli::command_registry();
  std::sort(reg.begin(), reg.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  for (auto& c : reg) c.setup(app);
  // --version works without a subcommand.
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--version") {
      std::printf("danceformer %s\n", DANCEFORMER_VERSION);
      return 0;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : static_cast<int>(df::ErrorKind::kUsage);
  } catch (const df::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return e.exit_code();
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "error: out of memory\n");
    return static_cast<int>(df::ErrorKind::kInternal);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return static_cast<int>(df::ErrorKind::kInternal);
  }
  return 0;
}
