// The public C++ API (include/danceformer/danceformer.h) over the pipeline (src/pipeline): the
// same calls `danceformer generate` makes, the project's df::Error translated to the public
// exception types with the same messages.
#include "danceformer/danceformer.h"

#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <mutex>
#include <new>
#include <system_error>
#include <utility>

#include "audio/audio.h"
#include "base/error.h"
#include "model/generator.h"
#include "motion/skeleton.h"
#include "pipeline/bundled.h"
#include "pipeline/export.h"
#include "pipeline/pipeline.h"

namespace danceformer {

namespace fs = std::filesystem;

Error::Error(Kind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}
Error::~Error() = default;
UsageError::UsageError(const std::string& what) : Error(Kind::kUsage, what) {}
UsageError::~UsageError() = default;
InputError::InputError(const std::string& what) : Error(Kind::kInput, what) {}
InputError::~InputError() = default;
ModelError::ModelError(const std::string& what) : Error(Kind::kModel, what) {}
ModelError::~ModelError() = default;
OutputError::OutputError(const std::string& what) : Error(Kind::kOutput, what) {}
OutputError::~OutputError() = default;
InternalError::InternalError(const std::string& what) : Error(Kind::kInternal, what) {}
InternalError::~InternalError() = default;

namespace {

[[noreturn]] void rethrow_public(const df::Error& e) {
  switch (e.kind()) {
    case df::ErrorKind::kUsage: throw UsageError(e.what());
    case df::ErrorKind::kInput: throw InputError(e.what());
    case df::ErrorKind::kModel: throw ModelError(e.what());
    case df::ErrorKind::kOutput: throw OutputError(e.what());
    case df::ErrorKind::kInternal:
    case df::ErrorKind::kInterrupted: break;
  }
  throw InternalError(e.what());
}

// Runs f, turning the project's errors into the public ones (same messages).
template <class F>
auto translated(F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const Error&) {
    throw;
  } catch (const df::Error& e) {
    rethrow_public(e);
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception& e) {
    throw InternalError(e.what());
  }
}

// The folder of this shared library (empty when linked statically or unknown).
fs::path library_dir() {
  Dl_info info{};
  if (::dladdr(reinterpret_cast<void*>(&library_dir), &info) == 0 || !info.dli_fname) return {};
  std::error_code ec;
  const fs::path so = fs::canonical(info.dli_fname, ec);
  if (ec || so == fs::canonical("/proc/self/exe", ec)) return {};
  return so.parent_path();
}

constexpr const char* kModelFile = "danceformer-default.dfm";

std::vector<fs::path> model_candidates() {
  std::vector<fs::path> c;
  if (const fs::path lib = library_dir(); !lib.empty())
    c.push_back(lib / DANCEFORMER_LIB_TO_DATA / kModelFile);
  if (const fs::path exe = df::pipeline::exe_dir(); !exe.empty()) {
    c.push_back(exe / ".." / ".." / df::pipeline::default_model_rel());
    c.push_back(exe / ".." / "share" / "danceformer" / kModelFile);
  }
  return c;
}

fs::path find_default_model() {
  if (const char* env = std::getenv("DANCEFORMER_MODEL"); env && *env) return env;
  const std::vector<fs::path> c = model_candidates();
  std::error_code ec;
  for (const auto& p : c)
    if (fs::is_regular_file(p, ec)) return fs::weakly_canonical(p, ec);
  std::string tried;
  for (const auto& p : c) tried += "\n  " + p.lexically_normal().string();
  throw df::model_error("no model file found: the default model ", kModelFile, " is in none of", tried,
                        "\n(set GenerateOptions::model_path or $DANCEFORMER_MODEL)");
}

// The last model loaded, kept while its file is unchanged (a Generator is immutable and may run
// concurrently): a second dance does not read the model again.
std::shared_ptr<const df::model::Generator> load_generator(const fs::path& path) {
  struct Entry {
    fs::path path;
    std::uintmax_t size = 0;
    fs::file_time_type mtime{};
    std::shared_ptr<const df::model::Generator> gen;
  };
  static std::mutex mu;
  static Entry last;
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  const fs::file_time_type mtime = ec ? fs::file_time_type{} : fs::last_write_time(path, ec);
  const bool stat_ok = !ec;
  {
    std::lock_guard<std::mutex> lock(mu);
    if (stat_ok && last.gen && last.path == path && last.size == size && last.mtime == mtime) return last.gen;
  }
  auto gen = std::make_shared<const df::model::Generator>(path);  // throws model_error
  if (stat_ok) {
    std::lock_guard<std::mutex> lock(mu);
    last = {path, size, mtime, gen};
  }
  return gen;
}

void check_fps(double fps, const char* what) {
  if (!(fps > 0 && fps <= 1000)) throw df::usage_error(what, ": fps must be in (0, 1000], got ", fps);
}

JointPositions positions_of(const df::motion::Pose& pose) {
  const auto w = df::motion::forward_kinematics(df::motion::smpl_skeleton(), pose).positions_m;
  JointPositions out;
  for (int j = 0; j < kNumJoints; ++j) out[static_cast<size_t>(j)] = {w[j].x, w[j].y, w[j].z};
  return out;
}

}  // namespace

struct Dance::Impl {
  df::pipeline::Dance d;
};

Dance::Dance(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Dance::Dance(const Dance& o) : impl_(std::make_unique<Impl>(*o.impl_)) {}
Dance::Dance(Dance&&) noexcept = default;
Dance& Dance::operator=(const Dance& o) {
  if (this != &o) impl_ = std::make_unique<Impl>(*o.impl_);
  return *this;
}
Dance& Dance::operator=(Dance&&) noexcept = default;
Dance::~Dance() = default;

void Dance::save(const fs::path& path, const SaveOptions& options) const {
  translated([&] {
    df::pipeline::ExportOptions e;
    e.rig = df::motion::rig_from_string(options.rig);
    e.bake = options.bake;
    df::pipeline::write_output(impl_->d, path, e);
  });
}

double Dance::duration_s() const { return impl_->d.end_s(); }
double Dance::song_duration_s() const { return impl_->d.song_duration_s; }
double Dance::fps() const { return impl_->d.fps; }
std::vector<double> Dance::beat_times() const { return impl_->d.music_beats; }
std::vector<double> Dance::key_times() const {
  const df::pipeline::Dance& d = impl_->d;
  return d.curves ? d.curves->raw().beat_times_s : d.music_beats_inside();
}
double Dance::tempo_bpm() const { return impl_->d.tempo_bpm; }

JointPositions Dance::joint_positions_at(double t) const {
  return translated([&] {
    if (!std::isfinite(t)) throw df::usage_error("joint_positions_at: time ", t, " is not finite");
    return positions_of(impl_->d.pose_at(std::clamp(t, 0.0, duration_s())));
  });
}

std::vector<JointPositions> Dance::joint_positions(double fps) const {
  return translated([&] {
    check_fps(fps, "joint_positions");
    const double end = duration_s();
    const int frames = static_cast<int>(std::floor(end * fps + 1e-9)) + 1;
    std::vector<JointPositions> out;
    out.reserve(static_cast<size_t>(frames));
    for (int k = 0; k < frames; ++k) out.push_back(positions_of(impl_->d.pose_at(std::min(end, k / fps))));
    return out;
  });
}

Dance generate(const fs::path& song, const GenerateOptions& options) {
  return translated([&] {
    df::pipeline::Options po;
    po.seed = options.seed;
    po.fps = options.fps;
    po.bpm = options.bpm;
    po.beat_times = options.beat_times;
    po.keyposes_file = options.keyposes;
    po.cleanup = options.cleanup;
    po.max_key_bpm = options.max_key_bpm;
    po.energy_scale = options.energy;
    po.pulse_depth = options.pulse;
    df::pipeline::check_options(po);
    if (song.empty()) throw df::usage_error("generate: no song given");
    // The model (the last one kept) beside the decoding, its errors first, as the command.
    const fs::path model_path = options.model_path.empty() ? find_default_model() : options.model_path;
    df::pipeline::Loaded in = df::pipeline::load_model_and_song([&] { return load_generator(model_path); },
                                                                model_path, song, po);
    auto impl = std::make_unique<Dance::Impl>();
    // Given away: make_dance frees the samples once the beats are tracked (docs/PERFORMANCE.md).
    impl->d = df::pipeline::make_dance(*in.gen, std::move(in.audio), po, in.side, song.string());
    return Dance(std::move(impl));
  });
}

const std::array<const char*, kNumJoints>& joint_names() {
  static const std::array<std::string, kNumJoints> text = [] {
    std::array<std::string, kNumJoints> n;
    for (int j = 0; j < kNumJoints; ++j) n[static_cast<size_t>(j)] = std::string(df::motion::smpl_skeleton().names[j]);
    return n;
  }();
  static const std::array<const char*, kNumJoints> names = [] {
    std::array<const char*, kNumJoints> n{};
    for (int j = 0; j < kNumJoints; ++j) n[static_cast<size_t>(j)] = text[static_cast<size_t>(j)].c_str();
    return n;
  }();
  return names;
}

const std::array<int, kNumJoints>& joint_parents() {
  static const std::array<int, kNumJoints> parents = [] {
    std::array<int, kNumJoints> p{};
    for (int j = 0; j < kNumJoints; ++j) p[static_cast<size_t>(j)] = df::motion::smpl_skeleton().parents[j];
    return p;
  }();
  return parents;
}

fs::path default_model_path() {
  return translated([] { return find_default_model(); });
}

std::string version() { return DANCEFORMER_VERSION_STRING; }

}  // namespace danceformer
