// danceformer: music to 3D dance on the 24-joint SMPL skeleton, as a C++ library.
//
//   #include <danceformer/danceformer.h>
//
//   danceformer::GenerateOptions o;
//   o.seed = 1;
//   danceformer::Dance d = danceformer::generate("song.mp3", o);  // throws danceformer::Error
//   d.save("dance.glb");                                          // .glb .gltf .fbx .bvh .json
//   auto frames = d.joint_positions(60);                          // [frame][joint] = {x, y, z}, metres, y up
//
// The same dance as `danceformer generate song.mp3 --seed 1 -o dance.glb` (the command runs the
// same code). C++17; link danceformer::danceformer (CMake: find_package(danceformer)) or
// `pkg-config --cflags --libs danceformer`. No other header of the project is needed. Docs:
// docs/API.md. Thread safety: generate may run concurrently; a Dance is immutable.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#if defined(_WIN32)
#define DANCEFORMER_API
#else
#define DANCEFORMER_API __attribute__((visibility("default")))
#endif

namespace danceformer {

// ---- Errors: every failure throws one of these (what() is the command line's message). ----

class DANCEFORMER_API Error : public std::runtime_error {
 public:
  // The cause; its value is the exit code `danceformer` gives for it (docs/CLI.md).
  enum class Kind : int { kUsage = 1, kInput = 2, kModel = 3, kOutput = 4, kInternal = 5 };
  Error(Kind kind, const std::string& what);
  ~Error() override;
  Kind kind() const noexcept { return kind_; }
  int exit_code() const noexcept { return static_cast<int>(kind_); }

 private:
  Kind kind_;
};
// A bad option (GenerateOptions, SaveOptions, an fps) or an unknown output extension.
class DANCEFORMER_API UsageError : public Error {
 public:
  explicit UsageError(const std::string& what);
  ~UsageError() override;
};
// A missing, unreadable or unsupported song or file (beats, key poses), or a song with too few beats.
class DANCEFORMER_API InputError : public Error {
 public:
  explicit InputError(const std::string& what);
  ~InputError() override;
};
// A missing, corrupt or incompatible model file.
class DANCEFORMER_API ModelError : public Error {
 public:
  explicit ModelError(const std::string& what);
  ~ModelError() override;
};
// An output that cannot be written.
class DANCEFORMER_API OutputError : public Error {
 public:
  explicit OutputError(const std::string& what);
  ~OutputError() override;
};
// A bug: an invariant did not hold.
class DANCEFORMER_API InternalError : public Error {
 public:
  explicit InternalError(const std::string& what);
  ~InternalError() override;
};

// ---- Generation ----

// The options of `danceformer generate` (the flag in brackets).
struct GenerateOptions {
  std::uint64_t seed = 1;                 // [--seed] the same seed gives the same dance
  double fps = 60;                        // [--fps] frame rate of the dense motion, in (0, 1000]
  std::filesystem::path model_path;       // [--model] empty: the default model (default_model_path)
  double bpm = 0;                         // [--bpm] > 0: this tempo instead of estimating it
  std::vector<double> beat_times;         // [--beats] non-empty: these beat times (s) instead of tracking
  bool cleanup = true;                    // false: [--no-cleanup] the model's raw curves
  double max_key_bpm = 135;               // [--max-key-bpm] key poses on every k-th beat above this tempo; 0: every beat
  double energy = 1;                      // [--energy] the key poses' calibrated key speed times this, in [0.25, 4]
  double pulse = -1;                      // [--pulse] the beat pulse's depth on any key grid, in [0, 0.9]; < 0: the model's
  std::filesystem::path keyposes;         // [--keyposes] an (edited) dance's .json: its beats and key poses
};

// How Dance::save writes (the flag in brackets).
struct SaveOptions {
  std::string rig = "smpl";  // [--rig] joint names: smpl, mixamo, unreal or unity (docs/FORMATS.md)
  bool bake = false;         // [--bake] glTF of an uncleaned dance: LINEAR keys at the fps, not the curves' CUBICSPLINE keys
};

inline constexpr int kNumJoints = 24;
using Vec3 = std::array<double, 3>;              // metres, y up
using JointPositions = std::array<Vec3, kNumJoints>;  // world positions of the SMPL joints, SMPL order

class DANCEFORMER_API Dance {
 public:
  Dance(const Dance&);
  Dance(Dance&&) noexcept;
  Dance& operator=(const Dance&);
  Dance& operator=(Dance&&) noexcept;
  ~Dance();

  // Writes the dance; the format from the extension, as `danceformer generate -o`: .glb / .gltf
  // (cleaned: LINEAR keys at every frame; no cleanup: CUBICSPLINE keys, the curves: exact, or on
  // a beat pulse within 0.2 mm),
  // .fbx, .bvh (every frame), .json (beats, key poses, curves: the file to edit for keyposes).
  // The file is written atomically. Throws UsageError (extension, rig), OutputError.
  void save(const std::filesystem::path& path, const SaveOptions& options = {}) const;

  // The dance's length (s): its last key's time, the song's duration less 1 ms (the dance covers
  // the song; with keyposes: the file's last beat).
  double duration_s() const;
  // The song's decoded duration (s).
  double song_duration_s() const;
  // The frame rate of the dense motion (GenerateOptions::fps).
  double fps() const;
  // The music's beats (s): tracked, from bpm, or given (beat_times / the key poses' file).
  std::vector<double> beat_times() const;
  // The times of the key poses (s): the beats the dance was made on, extended to cover the song.
  std::vector<double> key_times() const;
  // The tracked tempo (BPM; 0 when the beats were given).
  double tempo_bpm() const;

  // World joint positions (metres, y up) at time t (s, clamped to [0, duration_s]): the dense
  // (cleaned) motion interpolated, with no cleanup the exact curves, i.e. what the saved file
  // plays.
  JointPositions joint_positions_at(double t) const;
  // The positions at t = k / fps for k = 0 .. floor(duration_s * fps). Throws UsageError for
  // fps outside (0, 1000].
  std::vector<JointPositions> joint_positions(double fps) const;

 private:
  struct Impl;
  explicit Dance(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  friend Dance generate(const std::filesystem::path&, const GenerateOptions&);
};

// Decodes the song (WAV, FLAC, OGG, MP3, ...), tracks its beats and makes a dance, exactly as
// `danceformer generate` does. Throws UsageError (an option), InputError (the song, a file),
// ModelError (the model).
DANCEFORMER_API Dance generate(const std::filesystem::path& song, const GenerateOptions& options = {});

// The SMPL joint names (Pelvis, L_Hip, ...) and parents (-1 for the root), in joint order.
DANCEFORMER_API const std::array<const char*, kNumJoints>& joint_names();
DANCEFORMER_API const std::array<int, kNumJoints>& joint_parents();

// Where generate finds the default model (docs/API.md): $DANCEFORMER_MODEL when set, else the
// first file danceformer-default.dfm that exists of <the library's folder>/../share/danceformer/
// (an install: <prefix>/lib -> <prefix>/share/danceformer; the build folder has the same
// layout), <the program's folder>/../../models/ (a checkout's build/bin) and
// <the program's folder>/../share/danceformer/. Throws ModelError listing them when none does.
DANCEFORMER_API std::filesystem::path default_model_path();

// The library's version, "MAJOR.MINOR.PATCH".
DANCEFORMER_API std::string version();

}  // namespace danceformer
