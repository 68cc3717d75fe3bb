// danceformer beats SONG [-o FILE] [--bpm X] [--reference FILE] [--librosa] [--tightness X]
// Tracks the beats of a song: the tempo on stderr, one beat time in seconds per line (6
// decimals) on stdout or in FILE (written atomically). With --reference, scores the beats
// against a reference beat file with the mir_eval metrics (printed on stderr);
// `beats --estimate EST --reference REF` scores another tracker's beat file the same way.
#include <cstdio>
#include <string>
#include <memory>
#include <sstream>

#include "audio/audio.h"
#include "audio/beats.h"
#include "base/error.h"
#include "base/file.h"
#include "command.h"
#include "eval/beat_metrics.h"

namespace {

struct BeatsOptions {
  std::string song;
  std::string output;
  double bpm = 0;
  std::string reference;
  double trim_s = 5.0;
  double tightness = 0;  // 0: the default of BeatOptions (or of --librosa)
  bool librosa = false;
  double shift_s = 0.0;
  std::string estimate;
};

void run_beats(const BeatsOptions& o) {
  // Validate the options before the (long) analysis, and the reference before writing anything.
  if (o.bpm != 0 && !(o.bpm > 0 && o.bpm <= 1000)) throw df::usage_error("--bpm must be in (0, 1000], got ", o.bpm);
  std::vector<double> reference;
  if (!o.reference.empty()) reference = df::audio::read_beat_file(o.reference);
  if (!o.estimate.empty()) {
    // Score another tracker's beats (e.g. aubio's) the same way, without tracking.
    if (o.reference.empty()) throw df::usage_error("--estimate needs --reference");
    const std::vector<double> est = df::audio::read_beat_file(o.estimate);
    const df::eval::BeatScores s = df::eval::evaluate_beats(reference, est, o.trim_s);
    std::fprintf(stderr, "scores of %s against %s (beats before %.1f s ignored, as mir_eval):\n", o.estimate.c_str(),
                 o.reference.c_str(), o.trim_s);
    for (const auto& [name, value] : s.named()) std::fprintf(stderr, "  %-32s %.6f\n", name.c_str(), value);
    return;
  }
  if (o.song.empty()) throw df::usage_error("beats: SONG is required");
  const df::audio::Audio audio = df::audio::load_audio(o.song);
  df::audio::BeatOptions bo = o.librosa ? df::audio::BeatOptions::librosa() : df::audio::BeatOptions{};
  if (o.bpm > 0) bo.bpm = o.bpm;
  if (o.tightness > 0) bo.tightness = o.tightness;
  df::audio::BeatResult r = df::audio::track_beats(audio, bo);
  if (o.shift_s != 0) {
    std::vector<double> moved;
    for (double t : r.beat_times_s) if (t + o.shift_s >= 0) moved.push_back(t + o.shift_s);
    r.beat_times_s = std::move(moved);
  }
  std::ostringstream text;
  char buf[64];
  for (double t : r.beat_times_s) {
    std::snprintf(buf, sizeof buf, "%.6f\n", t);
    text << buf;
  }
  if (r.sections.size() > 1) {
    std::string list;
    for (const auto& sec : r.sections) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%s%.2f BPM from %.1f s", list.empty() ? "" : ", ", sec.bpm, sec.start_s);
      list += buf;
    }
    std::fprintf(stderr, "tempo changes: %s (docs/AUDIO.md \"Tempo changes\")\n", list.c_str());
  }
  std::fprintf(stderr, "tempo: %.2f BPM%s, %zu beats, %.2f s of audio\n", r.tempo_bpm, o.bpm > 0 ? " (given)" : "",
               r.beat_times_s.size(), audio.duration_s);
  if (!o.reference.empty()) {
    const df::eval::BeatScores s = df::eval::evaluate_beats(reference, r.beat_times_s, o.trim_s);
    std::fprintf(stderr, "scores against %s (beats before %.1f s ignored, as mir_eval):\n", o.reference.c_str(), o.trim_s);
    for (const auto& [name, value] : s.named()) std::fprintf(stderr, "  %-32s %.6f\n", name.c_str(), value);
  }
  if (o.output.empty()) {
    std::fputs(text.str().c_str(), stdout);
    std::fflush(stdout);
  } else {
    df::write_file_atomic(o.output, text.str());
  }
}

void setup_beats(CLI::App& app) {
  auto o = std::make_shared<BeatsOptions>();
  CLI::App* cmd = app.add_subcommand("beats", "Track the beats of a song (tempo on stderr, beat times in seconds)");
  cmd->add_option("song", o->song, "Audio file (WAV, FLAC, OGG/Vorbis, Opus, MP3, M4A/AAC, or any other FFmpeg plays)");
  cmd->add_option("-o,--output", o->output, "Write the beat times here (one per line) instead of stdout");
  cmd->add_option("--bpm", o->bpm, "Use this tempo instead of estimating it (the beats are still placed by the tracker)");
  cmd->add_option("--reference", o->reference, "Reference beat file: print the mir_eval beat scores");
  cmd->add_option("--trim", o->trim_s, "With --reference: ignore beats before this time in seconds (mir_eval: 5)");
  cmd->add_option("--tightness", o->tightness, "DP tightness (default 400, Ellis' MATLAB value; librosa: 100)")
      ->check(CLI::PositiveNumber);
  cmd->add_flag("--librosa", o->librosa,
                "Track exactly as librosa 0.10.2 beat_track does (tightness 100, whole-frame tempo, +46 ms latency)");
  cmd->add_option("--offset", o->shift_s, "Add this many seconds to every beat time (latency compensation; default 0)");
  cmd->add_option("--estimate", o->estimate, "Score this beat file (another tracker's) against --reference instead of tracking");
  cmd->callback([o] { run_beats(*o); });
}

}  // namespace

DANCEFORMER_COMMAND("beats", setup_beats);
