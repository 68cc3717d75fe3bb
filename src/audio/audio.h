// Decoding and resampling (docs/AUDIO.md): any file libsndfile opens (WAV, FLAC, OGG/Vorbis,
// Opus, MP3) and, where it cannot or stops early, any file FFmpeg's libraries play (M4A/AAC,
// ...), downmixed to mono and resampled to the analysis rate. A file that decodes only in part
// (cut short) is used with a warning that says how much was decoded.
//
//   df::audio::Audio a = df::audio::load_audio("song.mp3");   // mono, 22050 Hz
//   df::audio::BeatResult b = df::audio::track_beats(a);
#pragma once

#include <atomic>
#include <filesystem>
#include <string>
#include <vector>

namespace df::audio {

inline constexpr double kAnalysisRateHz = 22050.0;

struct Audio {
  std::vector<float> samples;   // mono, in [-1, 1]
  double sample_rate_hz = 0;    // after resampling
  double duration_s = 0;        // decoded duration of the source
  double source_rate_hz = 0;    // the file's own sample rate (0: unknown, taken as sample_rate_hz);
                                // the analysis ignores mel bands above its Nyquist frequency
  std::string source;           // the file it came from (for messages)
  int decode_parts = 1;         // how many threads' parts the decoding was spliced from (decode_threads)
};

// True when this build decodes through FFmpeg's libraries where libsndfile cannot.
bool have_ffmpeg_decoder();

// Decodes, downmixes to mono and resamples. Throws df::input_error naming the file for a
// missing, empty, corrupt or unsupported file, or one longer than max_duration_s. `stop`, when
// given and set (by another thread), ends the decoding at its next chunk with df::Error of kind
// kInterrupted: `generate` stops a song's decoding when the model it loads beside it fails.
// `decode_threads`: 0 decodes a seekable file of known length (WAV, FLAC, Ogg Vorbis; not MP3
// or Opus) on up to 4 threads (the machine's), each part at least 8 s and the song's source-rate
// mono samples at most 64 MB; 1 on this thread only. The samples are the same either way
// (docs/AUDIO.md "Decoding on several threads").
inline constexpr double kMaxAudioDurationS = 3 * 3600.0;
Audio load_audio(const std::filesystem::path& path, double target_rate_hz = kAnalysisRateHz,
                 double max_duration_s = kMaxAudioDurationS, const std::atomic<bool>* stop = nullptr,
                 int decode_threads = 0);

}  // namespace df::audio
