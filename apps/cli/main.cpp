// danceformer: music to 3D dance. One command, one subcommand per job (docs/CLI.md).
//
// Two executables share this main: build/bin/danceformer (every job that needs no LibTorch:
// generate, convert, evaluate, ...; it starts in milliseconds) and build/bin/danceformer-torch
// (train and bench, linked to LibTorch, whose ~290 shared libraries take about a second to
// load). `danceformer train ...` / `danceformer bench ...` replace the process with
// danceformer-torch beside it (execv, same arguments), so users only ever call danceformer.
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <memory>
#include <optional>
#include <vector>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <string>

#include "base/error.h"
#include "base/progress.h"
#include "bundled.h"
#include "command.h"
#include "memory_policy.h"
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

// ---- Help and "did you mean" ----

// One style of defaults in every --help: "(default X)" at the end of the description, never
// CLI11's "=X" after the type.
class HelpFormatter : public CLI::Formatter {
 public:
  std::string make_option_opts(const CLI::Option* opt) const override {
    std::string s = CLI::Formatter::make_option_opts(opt);
    const std::string d = opt->get_default_str();
    if (!d.empty() && opt->get_option_text().empty()) {
      const std::string tag = "=" + d;
      if (const auto at = s.find(tag); at != std::string::npos) s.erase(at, tag.size());
    }
    return s;
  }
  std::string make_option_desc(const CLI::Option* opt) const override {
    std::string desc = opt->get_description();
    const std::string d = opt->get_default_str();
    if (!d.empty() && desc.find("default") == std::string::npos) desc += " (default " + d + ")";
    return desc;
  }
};

// Levenshtein distance (insert, delete, substitute: 1 each).
std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

// The candidate nearest to `word` when it is near enough to be a typo (a third of its length,
// at least 2 edits), else "". A candidate that starts with the word (a cut-off name) also counts.
std::string nearest(const std::string& word, const std::vector<std::string>& candidates) {
  std::string best;
  std::size_t best_d = std::max<std::size_t>(2, word.size() / 3) + 1;
  for (const auto& c : candidates) {
    const std::size_t d = c.rfind(word, 0) == 0 && word.size() >= 3 ? 1 : edit_distance(word, c);
    if (d < best_d) best_d = d, best = c;
  }
  return best;
}

std::vector<std::string> option_names(const CLI::App* app) {
  std::vector<std::string> names;
  for (const CLI::Option* o : app->get_options()) {
    for (const auto& l : o->get_lnames()) names.push_back("--" + l);
    for (const auto& s : o->get_snames()) names.push_back("-" + s);
  }
  return names;
}

bool looks_like_output(const std::string& arg) {
  const auto dot = arg.rfind('.');
  if (dot == std::string::npos) return false;
  std::string e = arg.substr(dot + 1);
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e == "glb" || e == "gltf" || e == "fbx" || e == "bvh" || e == "json";
}

// For an unknown subcommand: "did you mean"; false when argv names a known one (or none).
bool unknown_subcommand(const CLI::App& app, int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.empty() || a[0] == '-') continue;
    std::vector<std::string> names;
    for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
      if (sub->get_name() == a) return false;
      names.push_back(sub->get_name());
    }
    const std::string guess = nearest(a, names);
    std::fprintf(stderr, "error: '%s' is not a danceformer command%s (danceformer --help lists them)\n", a.c_str(),
                 guess.empty() ? "" : ("; did you mean '" + guess + "'?").c_str());
    return true;
  }
  return false;
}

// The arguments CLI11 could not place, each with a hint.
void explain_extras(const CLI::App& app) {
  const CLI::App* cmd = &app;
  for (const CLI::App* sub : app.get_subcommands()) cmd = sub;
  const std::string where = cmd == &app ? std::string("danceformer") : "danceformer " + cmd->get_name();
  for (const std::string& raw : app.remaining(true)) {
    if (raw.size() > 1 && raw[0] == '-') {
      const std::string name = raw.substr(0, raw.find('='));
      const std::string guess = nearest(name, option_names(cmd));
      std::fprintf(stderr, "error: %s has no option '%s'%s (%s --help lists them)\n", where.c_str(), name.c_str(),
                   guess.empty() ? "" : ("; did you mean '" + guess + "'?").c_str(), where.c_str());
    } else if (looks_like_output(raw) && cmd->get_option_no_throw("-o")) {
      std::fprintf(stderr, "error: %s: unexpected argument '%s'; did you mean '-o %s'?\n", where.c_str(), raw.c_str(),
                   raw.c_str());
    } else {
      std::fprintf(stderr, "error: %s: unexpected argument '%s' (%s --help lists what it takes)\n", where.c_str(),
                   raw.c_str(), where.c_str());
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  // Arrays of 1 MiB and more mapped and unmapped on their own (memory_policy.h; `generate`
  // relaxes it for short songs).
  df::cli::return_memory_when_freed();
#ifdef DANCEFORMER_FORWARD_TORCH
  if (const int rc = forward_torch_command(argc, argv); rc >= 0) return rc;
#endif
  CLI::App app{"danceformer " DANCEFORMER_VERSION
               ": music to 3D dance on the SMPL skeleton (DanceFormer, AAAI 2022)"};
  app.require_subcommand(1);
  app.formatter(std::make_shared<HelpFormatter>());
  bool show_version = false;
  app.add_flag("--version", show_version, "Print the version and exit");
  // Before or after the subcommand's name: no progress line on stderr (there is none anyway
  // when stderr is not a terminal).
  bool quiet = false;
  app.add_flag("-q,--quiet", quiet, "No progress line on stderr (shown only on a terminal, for work over 1.5 s)");
  app.fallthrough();
  for (int i = 1; i < argc; ++i) quiet |= std::string(argv[i]) == "--quiet" || std::string(argv[i]) == "-q";
  // SIGINT / SIGTERM stop the work at its next progress point: staging folders and temporary
  // files are removed and child processes (ffmpeg) stopped before the exit (base/progress.h).
  df::install_interrupt_handlers();
  std::optional<df::ProgressLine> progress_line;
  progress_line.emplace(df::ProgressLine::wanted(quiet));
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
  if (unknown_subcommand(app, argc, argv)) return static_cast<int>(df::ErrorKind::kUsage);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ExtrasError& e) {
    progress_line.reset();
    explain_extras(app);
    return static_cast<int>(df::ErrorKind::kUsage);
  } catch (const CLI::ParseError& e) {
    progress_line.reset();
    const int rc = app.exit(e);
    return rc == 0 ? 0 : static_cast<int>(df::ErrorKind::kUsage);
  } catch (const df::Error& e) {
    progress_line.reset();
    std::fprintf(stderr, "error: %s\n", e.what());
    if (e.kind() == df::ErrorKind::kInterrupted && df::interrupt_signal() > 0) return 128 + df::interrupt_signal();
    return e.exit_code();
  } catch (const std::bad_alloc&) {
    progress_line.reset();
    std::fprintf(stderr, "error: out of memory\n");
    return static_cast<int>(df::ErrorKind::kInternal);
  } catch (const std::exception& e) {
    progress_line.reset();
    std::fprintf(stderr, "error: %s\n", e.what());
    return static_cast<int>(df::ErrorKind::kInternal);
  }
  return 0;
}
