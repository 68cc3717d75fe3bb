// danceformer: music to 3D dance. One command, one subcommand per job (docs/CLI.md).
//
// Two executables share this main: build/bin/danceformer (every job that needs no LibTorch:
// generate, convert, evaluate, ...; it starts in milliseconds) and build/bin/danceformer-torch
// (train and bench, linked to LibTorch, whose ~290 shared libraries take about a second to
// load). `danceformer train ...` / `danceformer bench ...` replace the process with
// danceformer-torch beside it (execv, same arguments), so users only ever call danceformer.
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <string>

#include "base/error.h"
#include "bundled.h"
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

namespace {

#ifdef DANCEFORMER_FORWARD_TORCH
struct TorchCommand {
  const char* name;
  const char* help;
};
constexpr TorchCommand kTorchCommands[] = {
    {"train", "Train the two DanTrans stages on a prepared dataset (L2 + adversarial, Adam, resumable "
              "checkpoints, data parallel over RANK/WORLD_SIZE processes; runs danceformer-torch)"},
    {"bench", "Measure the speed of parts of the system (runs danceformer-torch)"},
};

// The subcommand argv names: the first argument that is not an option.
const char* subcommand_of(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (argv[i][0] != '-') return argv[i];
  return nullptr;
}

// Replaces this process with danceformer-torch for the LibTorch commands; returns otherwise.
int forward_torch_command(int argc, char** argv) {
  const char* sub = subcommand_of(argc, argv);
  if (!sub) return -1;
  for (const auto& c : kTorchCommands) {
    if (std::strcmp(sub, c.name) != 0) continue;
    const std::filesystem::path dir = df::cli::exe_dir();
    if (dir.empty()) {
      std::fprintf(stderr, "error: '%s' runs danceformer-torch beside this executable, and /proc/self/exe "
                           "cannot be read to find it\n", sub);
      return static_cast<int>(df::ErrorKind::kInternal);
    }
    const std::filesystem::path torch_exe = dir / "danceformer-torch";
    std::error_code ec;
    if (!std::filesystem::exists(torch_exe, ec)) {
      std::fprintf(stderr,
                   "error: '%s' needs LibTorch: %s is missing (this build was configured without LibTorch; "
                   "configure with -Ddanceformer_with_torch=ON)\n",
                   sub, torch_exe.string().c_str());
      return static_cast<int>(df::ErrorKind::kUsage);
    }
    const std::string exe = torch_exe.string();
    argv[0] = const_cast<char*>(exe.c_str());
    ::execv(exe.c_str(), argv);
    std::fprintf(stderr, "error: cannot run %s: %s\n", exe.c_str(), std::strerror(errno));
    return static_cast<int>(df::ErrorKind::kInternal);
  }
  return -1;
}
#endif

}  // namespace

int main(int argc, char** argv) {
#ifdef DANCEFORMER_FORWARD_TORCH
  if (const int rc = forward_torch_command(argc, argv); rc >= 0) return rc;
#endif
  CLI::App app{"danceformer " DANCEFORMER_VERSION
               ": music to 3D dance on the SMPL skeleton (DanceFormer, AAAI 2022)"};
  app.require_subcommand(1);
  bool show_version = false;
  app.add_flag("--version", show_version, "Print the version and exit");
  auto& reg = df::cli::command_registry();
  std::sort(reg.begin(), reg.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  for (auto& c : reg) c.setup(app);
#ifdef DANCEFORMER_FORWARD_TORCH
  // Listed in --help; never parsed here (forward_torch_command ran first).
  for (const auto& c : kTorchCommands) app.add_subcommand(c.name, c.help)->allow_extras()->prefix_command();
#endif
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
