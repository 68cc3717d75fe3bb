// load_audio: libsndfile decoding and, where libsndfile cannot open a file or stops early,
// FFmpeg's libraries (libavformat / libavcodec / libswresample: M4A/AAC, the Opus files
// libsndfile stops in, WMA, ...); chunked downmix to mono and streaming resampling (soxr HQ, as
// librosa 0.10's default soxr_hq; libsamplerate SINC_MEDIUM when soxr is not available).
// Decoding streams: only the resampled mono samples are kept (88 KB per second of audio).
#include <sndfile.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <system_error>
#include <thread>
#include <atomic>
#include <utility>

#include "audio/audio.h"
#include "base/arena.h"
#include "base/error.h"
#include "base/log.h"
#include "base/parallel.h"
#include "base/progress.h"

#if DANCEFORMER_HAVE_SOXR
#include <soxr.h>
#else
#include <samplerate.h>
#endif

#if DANCEFORMER_HAVE_FFMPEG
#include <dlfcn.h>
extern "C" {
#include <libavcodec/avcodec.h>
#include <libavcodec/version.h>
#include <libavformat/avformat.h>
#include <libavformat/version.h>
#include <libavutil/opt.h>
#include <libavutil/version.h>
#include <libswresample/swresample.h>
#include <libswresample/version.h>
}
#endif

namespace df::audio {

namespace {

#if DANCEFORMER_HAVE_FFMPEG
constexpr const char* kFormats = "WAV, FLAC, OGG/Vorbis, Opus, MP3, M4A/AAC or any other format FFmpeg plays";
#else
constexpr const char* kFormats = "WAV, FLAC, OGG/Vorbis, Opus, MP3";
#endif
constexpr sf_count_t kChunkFrames = 1 << 16;

// True when the file holds fewer frames than its header says (cut off, e.g. a partial download):
// a header frame count beyond what was decoded (FLAC, ...; not MP3, whose count without a Xing
// header is an estimate) or, for WAV, where libsndfile clamps the data chunk to the file, its log
// line "data : N (should be M)" (N = 0 or 0xFFFFFFFF is a streaming writer's placeholder).
bool shorter_than_header(SNDFILE* f, const SF_INFO& info, sf_count_t decoded) {
  const bool exact_count = (info.format & SF_FORMAT_TYPEMASK) != SF_FORMAT_MPEG;
  if (exact_count && info.frames > 0 && info.frames != SF_COUNT_MAX && decoded < info.frames) return true;
  char log[4096] = {};
  sf_command(f, SFC_GET_LOG_INFO, log, sizeof log - 1);
  const char* data = std::strstr(log, "\ndata : ");
  if (!data) return false;
  const char* end = std::strchr(data + 1, '\n');
  const char* should = std::strstr(data, "(should be");
  if (!should || (end && should > end)) return false;
  const unsigned long long stated = std::strtoull(data + 8, nullptr, 10);
  return stated != 0 && stated != 0xFFFFFFFFull;
}

struct SndfileCloser {
  void operator()(SNDFILE* f) const { sf_close(f); }
};

// Streaming mono resampler: push chunks, then finish(); output appended to `out`.
class Resampler {
 public:
  Resampler(double in_rate, double out_rate, const std::string& source) : ratio_(out_rate / in_rate) {
#if DANCEFORMER_HAVE_SOXR
    soxr_error_t err = nullptr;
    const soxr_io_spec_t io = soxr_io_spec(SOXR_FLOAT32_I, SOXR_FLOAT32_I);
    const soxr_quality_spec_t q = soxr_quality_spec(SOXR_HQ, 0);  // ref: librosa 0.10 res_type='soxr_hq'
    const soxr_runtime_spec_t rt = soxr_runtime_spec(1);
    s_ = soxr_create(in_rate, out_rate, 1, &err, &io, &q, &rt);
    if (err || !s_) throw input_error(source, ": cannot resample from ", in_rate, " Hz: ", err ? err : "soxr_create failed");
#else
    int err = 0;
    s_ = src_new(SRC_SINC_MEDIUM_QUALITY, 1, &err);
    if (!s_) throw input_error(source, ": cannot resample from ", in_rate, " Hz: ", src_strerror(err));
#endif
    buf_.resize(static_cast<std::size_t>(kChunkFrames * std::max(1.0, ratio_)) + 1024);
  }
  ~Resampler() {
#if DANCEFORMER_HAVE_SOXR
    if (s_) soxr_delete(s_);
#else
    if (s_) src_delete(s_);
#endif
  }
  Resampler(const Resampler&) = delete;
  Resampler& operator=(const Resampler&) = delete;

  void push(const float* in, std::size_t n, bool last, std::vector<float>& out) {
#if DANCEFORMER_HAVE_SOXR
    std::size_t off = 0;
    do {
      std::size_t idone = 0, odone = 0;
      const soxr_error_t e = soxr_process(s_, n ? in + off : nullptr, n - off, &idone, buf_.data(), buf_.size(), &odone);
      if (e) throw internal_error("soxr_process: ", e);
      out.insert(out.end(), buf_.begin(), buf_.begin() + static_cast<long>(odone));
      off += idone;
      if (off >= n && (!last || odone == 0)) break;
    } while (true);
    if (last) {
      // flush: input pointer null signals the end of input
      while (true) {
        std::size_t odone = 0;
        const soxr_error_t e = soxr_process(s_, nullptr, 0, nullptr, buf_.data(), buf_.size(), &odone);
        if (e) throw internal_error("soxr_process: ", e);
        if (odone == 0) break;
        out.insert(out.end(), buf_.begin(), buf_.begin() + static_cast<long>(odone));
      }
    }
#else
    SRC_DATA d{};
    std::size_t off = 0;
    while (true) {
      d.data_in = in + off;
      d.input_frames = static_cast<long>(n - off);
      d.data_out = buf_.data();
      d.output_frames = static_cast<long>(buf_.size());
      d.src_ratio = ratio_;
      d.end_of_input = last ? 1 : 0;
      const int e = src_process(s_, &d);
      if (e) throw internal_error("src_process: ", src_strerror(e));
      out.insert(out.end(), buf_.begin(), buf_.begin() + d.output_frames_gen);
      off += static_cast<std::size_t>(d.input_frames_used);
      if (off >= n && (!last || d.output_frames_gen == 0)) break;
    }
#endif
  }

 private:
  double ratio_;
#if DANCEFORMER_HAVE_SOXR
  soxr_t s_ = nullptr;
#else
  SRC_STATE* s_ = nullptr;
#endif
  std::vector<float> buf_;
};


// What a decoder made of a file.
struct Decoded {
  bool opened = false;
  std::string open_error;     // why it could not open the file
  double rate = 0;            // the source's sample rate
  long long frames = 0;       // source frames decoded
  std::string stopped;        // why decoding stopped before the end ("" = it reached the end)
  bool truncated = false;     // libsndfile: fewer frames than the header says
  double stated_s = 0;        // the duration the header states (0 = none, or only an estimate)
  int parts = 1;              // the parts spliced (decode_sndfile on several threads)
};

using ChunkSink = std::function<void(const float* mono, std::size_t n)>;

// Decodes, downmixes (ref: librosa.to_mono = mean over channels) and passes mono chunks at the
// source rate to `begin(rate)` / `sink`. Throws input_error for headers out of range.
using Begin = std::function<void(double rate, double stated_s)>;

void check_header(const std::string& src, int channels, double rate) {
  if (channels < 1 || !(rate >= 1)) throw input_error(src, ": bad audio header (", channels, " channels, ", rate, " Hz)");
  if (channels > 256) throw input_error(src, ": ", channels, " channels is more than the 256 supported");
}

void mix_down(const float* inter, long long frames, int ch, float* mono) {
  for (long long i = 0; i < frames; ++i) {
    const float* fr = inter + i * ch;
    float s = 0.0f;
    for (int c = 0; c < ch; ++c) s += fr[c];
    s /= static_cast<float>(ch);
    if (!std::isfinite(s)) s = 0.0f;  // a float file with NaN / Inf samples
    mono[i] = std::clamp(s, -1.0f, 1.0f);
  }
}

// The first bytes of the file.
std::string head_bytes(const std::filesystem::path& p, std::size_t n) {
  std::ifstream in(p, std::ios::binary);
  std::string b(n, '\0');
  in.read(b.data(), static_cast<std::streamsize>(n));
  b.resize(static_cast<std::size_t>(std::max<std::streamsize>(0, in.gcount())));
  return b;
}

// MPEG audio by content: an ID3v2 tag or an MPEG frame sync at the start.
bool looks_like_mpeg(const std::string& h) {
  if (h.rfind("ID3", 0) == 0) return true;
  return h.size() >= 2 && static_cast<unsigned char>(h[0]) == 0xFF && (static_cast<unsigned char>(h[1]) & 0xE0) == 0xE0;
}

// libsndfile takes a file it does not recognise by content as MPEG when it is named so, and
// its mpg123 then prints "Illegal Audio-MPEG-Header" notes: such a file goes to FFmpeg only.
bool named_mpeg(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e == ".mp1" || e == ".mp2" || e == ".mp3" || e == ".mpeg" || e == ".mpg";
}

// A text file (no control bytes but tab / newline / carriage return in its first 512 bytes).
bool looks_like_text(const std::string& h) {
  if (h.empty()) return false;
  for (unsigned char c : h)
    if (c < 0x20 && c != '\t' && c != '\n' && c != '\r') return false;
  return true;
}

// An Ogg stream (Vorbis, Opus, FLAC in Ogg) cut short: its last page is incomplete or is not
// marked end-of-stream. ref: RFC 3533 §6 (page header: "OggS", version, header_type with 0x04 =
// EOS, granule, serial, sequence, CRC, segment count, segment table).
bool ogg_cut_short(const std::filesystem::path& p, const std::string& head) {
  if (head.rfind("OggS", 0) != 0) return false;
  std::error_code ec;
  const auto size = std::filesystem::file_size(p, ec);
  if (ec) return false;
  const std::uintmax_t tail_len = std::min<std::uintmax_t>(size, 256 * 1024);
  std::ifstream in(p, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(size - tail_len));
  std::string t(static_cast<std::size_t>(tail_len), '\0');
  in.read(t.data(), static_cast<std::streamsize>(tail_len));
  // Walk the complete pages from the first capture pattern found in the tail.
  std::size_t pos = t.find("OggS");
  bool any = false, last_eos = false;
  while (pos != std::string::npos && pos + 27 <= t.size()) {
    const auto u8 = [&](std::size_t i) { return static_cast<unsigned char>(t[pos + i]); };
    const int segs = u8(26);
    if (pos + 27 + segs > t.size()) return true;  // header cut
    std::size_t body = 0;
    for (int i = 0; i < segs; ++i) body += u8(27 + static_cast<std::size_t>(i));
    const std::size_t end = pos + 27 + segs + body;
    if (end > t.size()) return true;  // page body cut
    any = true;
    last_eos = (u8(5) & 0x04) != 0;
    if (end == t.size()) break;
    if (t.compare(end, 4, "OggS") != 0) {  // not at a page boundary: resynchronise
      pos = t.find("OggS", end);
      continue;
    }
    pos = end;
  }
  return any && !last_eos;
}

// Decoding on several threads (docs/AUDIO.md "Decoding on several threads"): the file is cut
// into parts at frames s_1 < s_2 < ...; part 0 streams to the sink on the calling thread while
// each later part, on a thread of its own, seeks a second handle to kSeamFrames before its start
// and decodes to kSeamFrames past its end into a mono buffer. A seek is not always where it
// says (libsndfile's Ogg Vorbis seek lands a little off on some files, measured on the bundled
// example), so no part is trusted by its position: at each seam the last kMatchFrames frames
// before s_i, from the part before, must occur exactly once, bit for bit, in the part's first
// 2 kSeamFrames + kMatchFrames frames; the part continues from there. Where a seam does not
// match (or a part failed, or got no thread), part 0's handle decodes the rest in sequence, as
// with one thread. So the samples are always those of the sequential decode.
constexpr sf_count_t kSeamFrames = 8192;
constexpr sf_count_t kMatchFrames = 2048;
constexpr double kMinPartS = 8;                          // no part shorter
constexpr double kMaxBufferedBytes = 64.0 * 1024 * 1024; // the later parts' buffers, at most
constexpr int kMaxDecodeThreads = 4;
constexpr sf_count_t kPartChunkFrames = 8192;            // a part's reads (its interleaved buffer: reused, small)

struct Part {
  sf_count_t from = 0, to = 0;    // frames asked for: [from, to) (to = end: the file's end)
  std::unique_ptr<FloatArena> arena;  // huge pages: a fresh buffer's 4 KiB pages cost a fault each
  std::span<float> buf;           // room for to - from mono frames
  std::size_t frames = 0;         // of which decoded
  bool ok = false;                // opened, seeked, read without error as far as asked
  const float* data() const { return buf.data(); }
  std::size_t size() const { return frames; }
};

void decode_part(const std::string& src, Part& part, const std::atomic<bool>& cancel, const std::atomic<bool>* stop) {
  auto cancelled = [&] {
    return cancel.load(std::memory_order_relaxed) || (stop && stop->load(std::memory_order_relaxed));
  };
  try {
    SF_INFO info{};
    std::unique_ptr<SNDFILE, SndfileCloser> f(sf_open(src.c_str(), SFM_READ, &info));
    if (!f || sf_seek(f.get(), part.from, SEEK_SET) < 0) return;
    const int ch = info.channels;
    const auto want = static_cast<std::size_t>(part.to - part.from);
    part.arena = std::make_unique<FloatArena>(want);
    part.buf = part.arena->take(want);
    std::vector<float> inter(static_cast<std::size_t>(kPartChunkFrames) * static_cast<std::size_t>(ch));
    sf_count_t left = part.to - part.from;
    while (left > 0 && !cancelled()) {
      const sf_count_t got = sf_readf_float(f.get(), inter.data(), std::min(kPartChunkFrames, left));
      if (got <= 0) break;
      mix_down(inter.data(), got, ch, part.buf.data() + part.frames);
      part.frames += static_cast<std::size_t>(got);
      left -= got;
    }
    part.ok = sf_error(f.get()) == 0 && !cancelled();
  } catch (const std::exception&) {  // out of memory: the sequential decode takes over
    part.ok = false;
  }
}

// Where the part's samples continue the `ref` frames that end at its nominal start: the index of
// the frame after the unique exact occurrence of ref in its first 2 kSeamFrames + kMatchFrames
// frames; -1 when ref does not occur or occurs more than once (silence).
long long seam(const std::vector<float>& ref, const Part& part) {
  const std::size_t m = ref.size(), span = std::min(part.size(), static_cast<std::size_t>(2 * kSeamFrames + kMatchFrames));
  long long found = -1;
  for (std::size_t j = 0; j + m <= span; ++j) {
    if (std::memcmp(part.data() + j, ref.data(), m * sizeof(float)) != 0) continue;
    if (found >= 0) return -1;
    found = static_cast<long long>(j + m);
  }
  return found;
}

Decoded decode_sndfile(const std::string& src, bool quiet, const Begin& begin, const ChunkSink& sink,
                       double max_duration_s, int threads, const std::atomic<bool>* stop) {
  Decoded d;
  std::optional<StderrSilencer> silence;  // mpg123's notes on stderr
  if (quiet) silence.emplace();
  SF_INFO info{};
  std::unique_ptr<SNDFILE, SndfileCloser> f(sf_open(src.c_str(), SFM_READ, &info));
  if (!f) {
    d.open_error = sf_strerror(nullptr);
    return d;
  }
  d.opened = true;
  check_header(src, info.channels, info.samplerate);
  d.rate = info.samplerate;
  const bool exact_count = (info.format & SF_FORMAT_TYPEMASK) != SF_FORMAT_MPEG;
  const bool known = info.frames > 0 && info.frames != SF_COUNT_MAX;
  if (exact_count && known) d.stated_s = info.frames / d.rate;
  if (known && info.frames / d.rate > max_duration_s) {
    throw input_error(src, ": ", info.frames / d.rate, " s of audio is longer than the ", max_duration_s,
                      " s supported");
  }
  begin(d.rate, known ? info.frames / d.rate : 0.0);
  const int ch = info.channels;
  std::vector<float> inter(static_cast<std::size_t>(kChunkFrames) * ch), mono(kChunkFrames);

  // The parts (one: no threads).
  int n = 1;
  // Not Opus: libsndfile states more frames than its Opus decoder gives (ffmpeg-made files:
  // 4 000-8 000 more), so its last part could never reach the stated end.
  const bool opus = (info.format & SF_FORMAT_SUBMASK) == SF_FORMAT_OPUS;
  if (exact_count && known && info.seekable && !opus && threads != 1) {
    const int want = threads > 0 ? threads : hardware_workers(kMaxDecodeThreads);
    const double by_length = std::floor(info.frames / d.rate / kMinPartS);
    const double by_memory = std::floor(kMaxBufferedBytes / (static_cast<double>(info.frames) * sizeof(float)) + 1);
    n = static_cast<int>(std::max(1.0, std::min({static_cast<double>(want), by_length, by_memory})));
  }
  std::vector<sf_count_t> start(static_cast<std::size_t>(n) + 1);
  for (int i = 0; i <= n; ++i) start[static_cast<std::size_t>(i)] = info.frames / n * i;
  start[static_cast<std::size_t>(n)] = n > 1 ? info.frames : SF_COUNT_MAX;
  std::vector<Part> parts(static_cast<std::size_t>(n));
  std::atomic<bool> cancel{false};
  std::vector<std::thread> workers;
  struct Join {  // the workers end before the parts do, also when the sink throws
    std::vector<std::thread>& w;
    std::atomic<bool>& cancel;
    ~Join() {
      cancel = true;
      for (auto& t : w) t.join();
    }
  } join{workers, cancel};
  for (int i = 1; i < n; ++i) {
    Part& p = parts[static_cast<std::size_t>(i)];
    p.from = start[static_cast<std::size_t>(i)] - kSeamFrames;
    p.to = i + 1 < n ? start[static_cast<std::size_t>(i) + 1] + kSeamFrames : info.frames + kSeamFrames;
    try {
      workers.emplace_back([&src, &p, &cancel, stop] { decode_part(src, p, cancel, stop); });
    } catch (const std::system_error&) {  // no thread to be had: the part stays not ok (sequential)
    }
  }

  std::vector<float> ref;  // the last kMatchFrames frames before the next seam
  auto read_sequential = [&](sf_count_t limit) {
    sf_count_t left = limit;
    while (left > 0) {
      const sf_count_t got = sf_readf_float(f.get(), inter.data(), std::min(kChunkFrames, left));
      if (got <= 0) break;
      mix_down(inter.data(), got, ch, mono.data());
      d.frames += got;
      left -= got;
      if (n > 1 && left < kMatchFrames) {  // keep the tail for the seam
        const sf_count_t keep = std::min(got, kMatchFrames - left);
        ref.insert(ref.end(), mono.data() + (got - keep), mono.data() + got);
      }
      sink(mono.data(), static_cast<std::size_t>(got));
    }
  };
  read_sequential(start[1]);
  bool spliced = n > 1 && d.frames == start[1] && sf_error(f.get()) == 0;
  if (spliced) {
    for (auto& t : workers) t.join();
    workers.clear();
    // Every seam first, so that a failed one falls back before anything past part 0 was passed on.
    // at[i]: where part i's frame s_i is in its buffer; `tail`: the kMatchFrames frames before
    // the next seam (part 0's from the sequential read, then each part's own once it matched).
    auto len = [&](int i) { return start[static_cast<std::size_t>(i) + 1] - start[static_cast<std::size_t>(i)]; };
    std::vector<long long> at(static_cast<std::size_t>(n), 0);
    std::vector<float> tail = std::move(ref);
    for (int i = 1; i < n && spliced; ++i) {
      const Part& p = parts[static_cast<std::size_t>(i)];
      const long long k = p.ok ? seam(tail, p) : -1;
      // The part must reach its end (the last: the file's stated end, where the sequential
      // decode stops; a seek that landed early decodes a little past it: the bundled example's
      // Vorbis stream starts 448 frames before its first sample, so its seeks land 448 frames
      // early). Short of it, the file is cut short, and the sequential decode says so.
      if (k < 0 || static_cast<long long>(p.size()) - k < len(i)) {
        spliced = false;
        break;
      }
      at[static_cast<std::size_t>(i)] = k;
      tail.assign(p.data() + k + len(i) - kMatchFrames, p.data() + k + len(i));
    }
    for (int i = 1; i < n && spliced; ++i) {
      const float* from = parts[static_cast<std::size_t>(i)].data() + at[static_cast<std::size_t>(i)];
      for (long long o = 0; o < len(i); o += kChunkFrames) {
        const long long k = std::min<long long>(kChunkFrames, len(i) - o);
        d.frames += k;
        sink(from + o, static_cast<std::size_t>(k));
      }
    }
  }
  if (spliced) d.parts = n;
  if (n > 1 && !spliced) {  // one thread from where part 0 ended
    cancel = true;
    read_sequential(SF_COUNT_MAX);
  }
  if (const int err = sf_error(f.get())) {
    d.stopped = sf_error_number(err);
  } else if (shorter_than_header(f.get(), info, d.frames)) {  // after a splice: a WAV's data chunk cut short
    d.truncated = true;
  }
  return d;
}

#if DANCEFORMER_HAVE_FFMPEG
// FFmpeg's libraries are loaded when a file needs them (dlopen), not linked: linked, they and their
// 120 dependencies (every codec's and protocol's) cost a process 48 ms at start on this project's
// VMs, a quarter of a 30 s dance, although WAV, FLAC, Ogg and Opus decode with libsndfile alone
// (docs/PERFORMANCE.md "Process start"). The sonames are those of the headers compiled against.
#define DF_FFMPEG_FUNCTIONS(X)                                                                       \
  X(avutil, av_log_set_level) X(avutil, av_strerror) X(avutil, av_frame_alloc) X(avutil, av_frame_free) \
  X(avutil, av_frame_unref) X(swresample, swr_alloc_set_opts2) X(swresample, swr_init)                \
  X(swresample, swr_free) X(swresample, swr_convert) X(avcodec, avcodec_alloc_context3)               \
  X(avcodec, avcodec_free_context) X(avcodec, avcodec_parameters_to_context) X(avcodec, avcodec_open2) \
  X(avcodec, avcodec_send_packet) X(avcodec, avcodec_receive_frame) X(avcodec, av_packet_alloc)       \
  X(avcodec, av_packet_free) X(avcodec, av_packet_unref) X(avformat, avformat_open_input)             \
  X(avformat, avformat_close_input) X(avformat, avformat_find_stream_info)                            \
  X(avformat, av_find_best_stream) X(avformat, av_read_frame)

struct Ffmpeg {
#define DF_FFMPEG_POINTER(lib, fn) decltype(&::fn) fn = nullptr;
  DF_FFMPEG_FUNCTIONS(DF_FFMPEG_POINTER)
#undef DF_FFMPEG_POINTER
  std::string error;  // why the libraries could not be loaded; empty: loaded
};

// Loaded once per process (thread-safe static initialisation); the libraries stay loaded.
const Ffmpeg& ffmpeg() {
  static const Ffmpeg loaded = [] {
    Ffmpeg f;
    void *h_avutil = nullptr, *h_swresample = nullptr, *h_avcodec = nullptr, *h_avformat = nullptr;
    const std::pair<const char*, void**> libs[] = {
        {"libavutil.so." AV_STRINGIFY(LIBAVUTIL_VERSION_MAJOR), &h_avutil},
        {"libswresample.so." AV_STRINGIFY(LIBSWRESAMPLE_VERSION_MAJOR), &h_swresample},
        {"libavcodec.so." AV_STRINGIFY(LIBAVCODEC_VERSION_MAJOR), &h_avcodec},
        {"libavformat.so." AV_STRINGIFY(LIBAVFORMAT_VERSION_MAJOR), &h_avformat}};
    for (const auto& [soname, handle] : libs) {
      *handle = ::dlopen(soname, RTLD_NOW | RTLD_LOCAL);
      if (!*handle) {
        const char* why = ::dlerror();
        f.error = std::string("FFmpeg's libraries could not be loaded (") + (why ? why : soname) + ")";
        return f;
      }
    }
#define DF_FFMPEG_LOAD(lib, fn)                                              \
    f.fn = reinterpret_cast<decltype(&::fn)>(::dlsym(h_##lib, #fn));        \
    if (!f.fn && f.error.empty()) f.error = "FFmpeg's lib" #lib " has no " #fn;
    DF_FFMPEG_FUNCTIONS(DF_FFMPEG_LOAD)
#undef DF_FFMPEG_LOAD
    return f;
  }();
  return loaded;
}

std::string av_error_text(int e) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {};
  ffmpeg().av_strerror(e, buf, sizeof buf);
  return buf;
}

Decoded decode_ffmpeg(const std::string& src, const Begin& begin, const ChunkSink& sink, double max_duration_s) {
  Decoded d;
  const Ffmpeg& ff = ffmpeg();
  if (!ff.error.empty()) {
    d.open_error = ff.error;
    return d;
  }
  ff.av_log_set_level(AV_LOG_QUIET);  // FFmpeg's own notes: our messages say what matters
  AVFormatContext* fmt = nullptr;
  int e = ff.avformat_open_input(&fmt, src.c_str(), nullptr, nullptr);
  if (e < 0) {
    d.open_error = av_error_text(e);
    return d;
  }
  std::unique_ptr<AVFormatContext*, void (*)(AVFormatContext**)> fmt_guard(&fmt, ff.avformat_close_input);
  if ((e = ff.avformat_find_stream_info(fmt, nullptr)) < 0) {
    d.open_error = av_error_text(e);
    return d;
  }
  const AVCodec* codec = nullptr;
  const int stream = ff.av_find_best_stream(fmt, AVMEDIA_TYPE_AUDIO, -1, -1, &codec, 0);
  if (stream < 0 || !codec) {
    d.open_error = stream == AVERROR_DECODER_NOT_FOUND ? "no decoder for its audio" : "no audio stream";
    return d;
  }
  AVStream* st = fmt->streams[stream];
  std::unique_ptr<AVCodecContext, void (*)(AVCodecContext*)> ctx(ff.avcodec_alloc_context3(codec), [](AVCodecContext* c) {
    ffmpeg().avcodec_free_context(&c);
  });
  if (!ctx || ff.avcodec_parameters_to_context(ctx.get(), st->codecpar) < 0 ||
      (e = ff.avcodec_open2(ctx.get(), codec, nullptr)) < 0) {
    d.open_error = "cannot open the " + std::string(codec->name) + " decoder";
    return d;
  }
  const int ch = ctx->ch_layout.nb_channels;
  check_header(src, ch, ctx->sample_rate);
  d.opened = true;
  d.rate = ctx->sample_rate;
  // The stated duration: the stream's, else the container's, unless FFmpeg only estimated it
  // from the bit rate (a CBR MP3 without a Xing header).
  if (fmt->duration_estimation_method != AVFMT_DURATION_FROM_BITRATE) {
    if (st->duration > 0 && st->duration != AV_NOPTS_VALUE)
      d.stated_s = static_cast<double>(st->duration) * av_q2d(st->time_base);
    else if (fmt->duration > 0 && fmt->duration != AV_NOPTS_VALUE)
      d.stated_s = static_cast<double>(fmt->duration) / AV_TIME_BASE;
  }
  const double estimate_s = fmt->duration > 0 && fmt->duration != AV_NOPTS_VALUE ? static_cast<double>(fmt->duration) / AV_TIME_BASE : 0.0;
  if (estimate_s > max_duration_s * 1.01 + 1) {
    throw input_error(src, ": ", estimate_s, " s of audio is longer than the ", max_duration_s, " s supported");
  }
  begin(d.rate, estimate_s);
  // Interleaved float at the source rate and channel count (the downmix is ours, as for libsndfile).
  SwrContext* swr = nullptr;
  if (ff.swr_alloc_set_opts2(&swr, &ctx->ch_layout, AV_SAMPLE_FMT_FLT, ctx->sample_rate, &ctx->ch_layout,
                          ctx->sample_fmt, ctx->sample_rate, 0, nullptr) < 0 || ff.swr_init(swr) < 0) {
    ff.swr_free(&swr);
    throw internal_error(src, ": cannot set up FFmpeg's sample format conversion");
  }
  std::unique_ptr<SwrContext*, void (*)(SwrContext**)> swr_guard(&swr, ff.swr_free);
  AVPacket* pkt = ff.av_packet_alloc();
  AVFrame* frame = ff.av_frame_alloc();
  std::unique_ptr<AVPacket*, void (*)(AVPacket**)> pkt_guard(&pkt, ff.av_packet_free);
  std::unique_ptr<AVFrame*, void (*)(AVFrame**)> frame_guard(&frame, ff.av_frame_free);
  std::vector<float> inter, mono;
  int bad_packets = 0;
  auto drain = [&]() {
    while (true) {
      const int r = ff.avcodec_receive_frame(ctx.get(), frame);
      if (r == AVERROR(EAGAIN) || r == AVERROR_EOF) return;
      if (r < 0) {
        ++bad_packets;
        return;
      }
      const int n = frame->nb_samples;
      inter.resize(static_cast<std::size_t>(n) * ch);
      mono.resize(static_cast<std::size_t>(n));
      std::uint8_t* out[1] = {reinterpret_cast<std::uint8_t*>(inter.data())};
      const int got = ff.swr_convert(swr, out, n, const_cast<const std::uint8_t**>(frame->extended_data), n);
      ff.av_frame_unref(frame);
      if (got <= 0) continue;
      mix_down(inter.data(), got, ch, mono.data());
      d.frames += got;
      sink(mono.data(), static_cast<std::size_t>(got));
    }
  };
  while (true) {
    const int r = ff.av_read_frame(fmt, pkt);
    if (r == AVERROR_EOF) break;
    if (r < 0) {
      d.stopped = av_error_text(r);
      break;
    }
    if (pkt->stream_index == stream) {
      if (ff.avcodec_send_packet(ctx.get(), pkt) < 0) ++bad_packets;
      drain();
    }
    ff.av_packet_unref(pkt);
  }
  ff.avcodec_send_packet(ctx.get(), nullptr);  // flush
  drain();
  if (d.stopped.empty() && bad_packets > 0 && d.frames > 0 &&
      static_cast<double>(bad_packets) > 0.01 * static_cast<double>(fmt->streams[stream]->nb_frames + 1))
    d.stopped = std::to_string(bad_packets) + " packets could not be decoded";
  return d;
}
// The duration an MPEG file's Xing / Info / VBRI header states (0 when it has none: FFmpeg then
// only estimates it from the bit rate). libsndfile gives no such count for MPEG.
double mpeg_stated_duration(const std::string& src) {
  const Ffmpeg& ff = ffmpeg();
  if (!ff.error.empty()) return 0;
  ff.av_log_set_level(AV_LOG_QUIET);
  AVFormatContext* fmt = nullptr;
  if (ff.avformat_open_input(&fmt, src.c_str(), nullptr, nullptr) < 0) return 0;
  double s = 0;
  if (ff.avformat_find_stream_info(fmt, nullptr) >= 0 && fmt->duration_estimation_method != AVFMT_DURATION_FROM_BITRATE &&
      fmt->duration > 0 && fmt->duration != AV_NOPTS_VALUE)
    s = static_cast<double>(fmt->duration) / AV_TIME_BASE;
  ff.avformat_close_input(&fmt);
  return s;
}
#endif

// Ends the part of a decode that counts as whole: a stated duration beyond what was decoded by
// more than 0.5 s and 1 %.
bool short_of_stated(const Decoded& d) {
  const double got = d.frames / d.rate;
  return d.truncated || (d.stated_s > 0 && d.stated_s - got > std::max(0.5, 0.01 * d.stated_s));
}

}  // namespace

bool have_ffmpeg_decoder() {
#if DANCEFORMER_HAVE_FFMPEG
  return ffmpeg().error.empty();
#else
  return false;
#endif
}

namespace {

// Before any decoding: the file exists, is a non-empty regular file, and the rate is sane.
void check_audio_file(const std::filesystem::path& path, double target_rate_hz) {
  const std::string src = path.string();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw input_error(src, ": no such file");
  if (std::filesystem::is_directory(path, ec)) throw input_error(src, ": is a directory, not an audio file");
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw input_error(src, ": cannot read: ", ec.message());
  if (size == 0) throw input_error(src, ": the file is empty (supported: ", kFormats, ")");
  if (!(target_rate_hz >= 1000 && target_rate_hz <= 384000)) {
    throw usage_error("load_audio: target rate ", target_rate_hz, " Hz is outside [1000, 384000]");
  }
}

// After the decoders: one clear error when nothing decoded (naming each decoder's reason), or a
// warning when the file decoded only in part.
void report_decode(const std::filesystem::path& path, const std::string& head, const Decoded& used,
                   const Decoded& sf, bool skip_sndfile, const std::string& ff_error) {
  const std::string src = path.string();
  if (!used.opened) {
    const std::string kind = "not a supported audio file, or a truncated / corrupt one";
    std::string why;
    if (!skip_sndfile) why = "libsndfile: " + sf.open_error;
    if (!ff_error.empty()) why += (why.empty() ? "" : "; ") + std::string("FFmpeg: ") + ff_error;
    throw input_error(src, ": ", kind, " (", why, why.empty() ? "" : "; ", "supported: ", kFormats, ")");
  }
  if (used.frames == 0) {
    throw input_error(src, ": no audio could be decoded (", used.stopped.empty() ? "no samples" : used.stopped,
                      "; supported: ", kFormats, ")");
  }
  const double got_s = static_cast<double>(used.frames) / used.rate;
  if (short_of_stated(used) && used.stated_s > got_s) {
    log_warn(src, ": the file is shorter than its header says (truncated?): ", got_s, " s of the ", used.stated_s,
             " s it states decode; using those ", got_s, " s");
  } else if (short_of_stated(used)) {
    log_warn(src, ": the file is shorter than its header says (truncated?); using the ", got_s, " s it holds");
  } else if (!used.stopped.empty()) {
    log_warn(src, ": decoding stopped early (", used.stopped, "); using the first ", got_s, " s");
  } else if (ogg_cut_short(path, head)) {
    log_warn(src, ": the Ogg stream ends without its last page (truncated?); using the ", got_s, " s it holds");
  }
}

}  // namespace

Audio load_audio(const std::filesystem::path& path, double target_rate_hz, double max_duration_s,
                 const std::atomic<bool>* stop, int decode_threads) {
  if (decode_threads < 0) throw internal_error("load_audio: decode_threads ", decode_threads, " < 0");
  const std::string src = path.string();
  check_audio_file(path, target_rate_hz);
  const std::string head = head_bytes(path, 512);
  const bool mpeg_content = looks_like_mpeg(head);

  // One decode into `a`: the resampler is made when the decoder knows the source rate.
  Audio a;
  std::unique_ptr<Resampler> rs;
  double in_rate = 0, max_frames = 0;
  double expect_frames = 0;  // the decoder's estimate, for the progress line
  auto begin = [&](double rate, double estimate_s) {
    in_rate = rate;
    const double ratio = target_rate_hz / rate;
    if (ratio > 256.0 || ratio < 1.0 / 256.0) {
      throw input_error(src, ": sample rate ", rate, " Hz cannot be resampled to ", target_rate_hz,
                        " Hz (ratio beyond 1:256)");
    }
    max_frames = max_duration_s * rate;
    expect_frames = estimate_s * rate;
    a = Audio{};
    a.source = src;
    a.sample_rate_hz = target_rate_hz;
    a.source_rate_hz = rate;
    if (estimate_s > 0) {
      a.samples.reserve(static_cast<std::size_t>(std::ceil(estimate_s * target_rate_hz)) + 4096);
      // 650 of the 30 s example's 2 500 page faults were its samples' first writes.
      advise_huge_pages(a.samples.data(), a.samples.capacity() * sizeof(float));
    }
    const bool resample = std::lround(rate) != std::lround(target_rate_hz) || std::abs(rate - target_rate_hz) > 1e-9;
    rs.reset();
    if (resample) rs = std::make_unique<Resampler>(rate, target_rate_hz, src);
  };
  long long pushed = 0;
  auto sink = [&](const float* mono, std::size_t n) {
    pushed += static_cast<long long>(n);
    if (stop && stop->load(std::memory_order_relaxed)) throw Error(ErrorKind::kInterrupted, src + ": decoding stopped");
    report_progress("decode", static_cast<double>(pushed), std::max(expect_frames, static_cast<double>(pushed) + 1));
    if (static_cast<double>(pushed) > max_frames) throw input_error(src, ": longer than the ", max_duration_s, " s supported");
    if (rs)
      rs->push(mono, n, false, a.samples);
    else
      a.samples.insert(a.samples.end(), mono, mono + n);
  };
  auto finish = [&](const Decoded& d) {
    if (rs) {
      rs->push(nullptr, 0, true, a.samples);
      // ref: librosa 0.10 resample: output length ceil(n * ratio) (fix_length pads / trims)
      const std::size_t want = static_cast<std::size_t>(std::ceil(static_cast<double>(d.frames) * target_rate_hz / in_rate));
      a.samples.resize(want, 0.0f);
    }
    // Only give back a large slack: shrink_to_fit copies, which would double the peak memory.
    if (a.samples.capacity() > a.samples.size() + a.samples.size() / 8 + 65536) a.samples.shrink_to_fit();
    a.duration_s = static_cast<double>(d.frames) / in_rate;
    a.decode_parts = d.parts;
    rs.reset();
  };

  // libsndfile first (what every test reference was made with), FFmpeg where it cannot open the
  // file or stops early; the longer decode wins.
  Decoded sf;
  const bool skip_sndfile = named_mpeg(path) && !mpeg_content;
  if (!skip_sndfile) {
    pushed = 0;
    sf = decode_sndfile(src, mpeg_content, begin, sink, max_duration_s, decode_threads, stop);
    if (sf.opened) finish(sf);
#if DANCEFORMER_HAVE_FFMPEG
    if (sf.opened && mpeg_content) sf.stated_s = mpeg_stated_duration(src);
#endif
  }
  const bool sf_whole = sf.opened && sf.frames > 0 && sf.stopped.empty() && !short_of_stated(sf);
  Decoded used = sf;
  std::string ff_error;
#if DANCEFORMER_HAVE_FFMPEG
  if (!sf_whole) {
    Audio keep;
    if (sf.opened && sf.frames > 0) keep = std::move(a);
    pushed = 0;
    const Decoded ff = decode_ffmpeg(src, begin, sink, max_duration_s);
    if (ff.opened) finish(ff);
    if (ff.opened && ff.frames / ff.rate > (sf.opened ? sf.frames / std::max(sf.rate, 1.0) : 0.0) + 1e-3) {
      used = ff;
      if (!sf.stopped.empty() && ff.stopped.empty() && !short_of_stated(ff)) used.stopped.clear();
    } else {
      if (!ff.opened) ff_error = ff.open_error;
      if (sf.opened && sf.frames > 0) a = std::move(keep);
      else if (ff.opened) used = ff;  // both empty: report FFmpeg's
    }
  }
#endif
  if ((!used.opened || used.frames == 0) && looks_like_text(head)) {
    throw input_error(src, ": a text file, not audio (supported: ", kFormats, ")");
  }
  report_progress("decode", 1, 1);
  report_decode(path, head, used, sf, skip_sndfile, ff_error);
  return a;
}

}  // namespace df::audio
