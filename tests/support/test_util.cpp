#include "test_util.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <string_view>
#include <thread>

extern char** environ;

namespace df::test {

namespace fs = std::filesystem;

namespace {
// Sets the test environment variables that are not set yet to the build's defaults, before any
// test runs, so that std::getenv gives the same answer under ctest and when run by hand.
[[maybe_unused]] const bool kDefaultEnvironment = [] {
  ::setenv("DANCEFORMER_SHARED_DATA", DF_TEST_DEFAULT_SHARED_DATA, 0);
  ::setenv("DANCEFORMER_SOURCE_DIR", DF_TEST_DEFAULT_SOURCE_DIR, 0);
  ::setenv("DANCEFORMER_BIN", DF_TEST_DEFAULT_BIN, 0);
  ::setenv("DANCEFORMER_BUILD_DIR", DF_TEST_DEFAULT_BUILD_DIR, 0);
  return true;
}();
}  // namespace

fs::path shared_data_dir() {
  const char* env = std::getenv("DANCEFORMER_SHARED_DATA");
  if (env == nullptr || !fs::is_directory(env)) return {};
  return fs::path(env);
}

fs::path source_dir() {
  const char* env = std::getenv("DANCEFORMER_SOURCE_DIR");
  return env ? fs::path(env) : fs::current_path();
}

TempDir::TempDir() {
  std::random_device rd;
  path_ = fs::temp_directory_path() / ("danceformer-test-" + std::to_string(::getpid()) + "-" +
                                       std::to_string(rd()));
  fs::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::permissions(path_, fs::perms::owner_all, fs::perm_options::add, ec);
  fs::remove_all(path_, ec);
}

std::vector<std::string> TempDir::files() const {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(path_)) out.push_back(e.path().filename().string());
  return out;
}

namespace {

// run_program with `path_env` as the child's PATH (empty: the parent's environment unchanged).
CliResult spawn(const std::vector<std::string>& argv, const fs::path& cwd, double timeout_s,
                const std::string& path_env) {
  TempDir io;
  const auto out_path = io / "stdout", err_path = io / "stderr";
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&fa, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::string dir = cwd.empty() ? std::string() : cwd.string();
#if defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 29))
  if (!dir.empty()) posix_spawn_file_actions_addchdir_np(&fa, dir.c_str());
#endif
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  std::vector<std::string> env_text;
  for (char** e = environ; *e; ++e) {
    if (!path_env.empty() && std::string_view(*e).starts_with("PATH=")) continue;
    env_text.emplace_back(*e);
  }
  if (!path_env.empty()) env_text.push_back("PATH=" + path_env);
  std::vector<char*> env;
  for (auto& e : env_text) env.push_back(e.data());
  env.push_back(nullptr);
  pid_t pid = 0;
  CliResult r;
  if (posix_spawnp(&pid, args[0], &fa, nullptr, args.data(), env.data()) != 0) {
    posix_spawn_file_actions_destroy(&fa);
    r.err = "cannot start " + argv[0];
    return r;
  }
  posix_spawn_file_actions_destroy(&fa);
  int status = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (true) {
    pid_t w = ::waitpid(pid, &status, WNOHANG);
    if (w == pid) break;
    if (std::chrono::steady_clock::now() > deadline) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      r.err = "timed out";
      r.exit_code = -2;
      return r;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.out = read_text(out_path);
  r.err = read_text(err_path);
  return r;
}

// The folder holding `program` on the PATH (empty when absent).
fs::path program_dir(const std::string& program) {
  const char* path = std::getenv("PATH");
  if (!path) return {};
  std::stringstream ss(path);
  std::string dir;
  while (std::getline(ss, dir, ':')) {
    if (::access((fs::path(dir) / program).c_str(), X_OK) == 0) return dir;
  }
  return {};
}

}  // namespace

CliResult run_program(const std::vector<std::string>& argv, const fs::path& cwd, double timeout_s) {
  return spawn(argv, cwd, timeout_s, {});
}

CliResult run_blender(const std::vector<std::string>& args, double timeout_s) {
  const fs::path dir = program_dir("blender");
  if (dir.empty()) return CliResult{-1, "", "blender is not on the PATH"};
  // Debian's Blender embeds the system Python and takes its home from the first python3 on
  // the PATH: under pyenv or a venv that is another Python, without numpy, and the import
  // script fails. The folder Blender is installed in (/usr/bin, beside the system python3) goes
  // first.
  const char* path = std::getenv("PATH");
  std::vector<std::string> argv{(dir / "blender").string()};
  argv.insert(argv.end(), args.begin(), args.end());
  const std::string rest = path && *path ? std::string(":") + path : std::string();
  return spawn(argv, {}, timeout_s, dir.string() + rest);
}

CliResult run_cli(const std::vector<std::string>& args, const fs::path& cwd) {
  const char* bin = std::getenv("DANCEFORMER_BIN");
  std::vector<std::string> argv{bin ? bin : "danceformer"};
  argv.insert(argv.end(), args.begin(), args.end());
  return run_program(argv, cwd);
}

bool have_program(const std::string& program) { return !program_dir(program).empty(); }

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

::testing::AssertionResult near(const motion::Vec3& a, const motion::Vec3& b, double tol) {
  const double d = motion::norm(a - b);
  if (d <= tol) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "(" << a.x << ", " << a.y << ", " << a.z << ") vs ("
                                       << b.x << ", " << b.y << ", " << b.z << "): distance " << d
                                       << " > " << tol;
}

::testing::AssertionResult same_rotation(const motion::Quat& a, const motion::Quat& b, double tol) {
  const double d = std::min(motion::norm(motion::Quat{a.x - b.x, a.y - b.y, a.z - b.z, a.w - b.w}),
                            motion::norm(motion::Quat{a.x + b.x, a.y + b.y, a.z + b.z, a.w + b.w}));
  if (d <= tol) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "(" << a.x << ", " << a.y << ", " << a.z << ", " << a.w
                                       << ") vs (" << b.x << ", " << b.y << ", " << b.z << ", "
                                       << b.w << "): distance " << d << " > " << tol;
}

void write_click_wav(const std::filesystem::path& path, double seconds, double period_s, const ClickWav& c) {
  const int n = static_cast<int>(seconds * c.rate);
  std::vector<std::int16_t> pcm(static_cast<std::size_t>(n), 0);
  for (double t0 = c.first_s; !c.silent && t0 < seconds; t0 += period_s) {
    const int s0 = static_cast<int>(t0 * c.rate);
    for (int i = 0; i < static_cast<int>(c.click_s * c.rate) && s0 + i < n; ++i) {
      const double t = static_cast<double>(i) / c.rate;
      pcm[static_cast<std::size_t>(s0 + i)] =
          static_cast<std::int16_t>(20000 * std::exp(-t / c.decay_s) * std::sin(2 * M_PI * 1000 * t));
    }
  }
  // ref: the canonical RIFF/WAVE header (44 bytes), PCM format 1, mono, 16 bit.
  std::string b;
  auto u32 = [&](std::uint32_t v) { b.append(reinterpret_cast<const char*>(&v), 4); };
  auto u16 = [&](std::uint16_t v) { b.append(reinterpret_cast<const char*>(&v), 2); };
  b += "RIFF";
  u32(static_cast<std::uint32_t>(36 + 2 * n));
  b += "WAVEfmt ";
  u32(16), u16(1), u16(1), u32(static_cast<std::uint32_t>(c.rate)), u32(static_cast<std::uint32_t>(2 * c.rate)), u16(2),
      u16(16);
  b += "data";
  u32(static_cast<std::uint32_t>(2 * n));
  b.append(reinterpret_cast<const char*>(pcm.data()), static_cast<std::size_t>(2 * n));
  write_text(path, b);
}

}  // namespace df::test
