// load_audio: libsndfile decoding, chunked downmix to mono and streaming resampling (soxr HQ,
// as librosa 0.10's default soxr_hq; libsamplerate SINC_MEDIUM when soxr is not available).
#include <sndfile.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <system_error>

#include "audio/audio.h"
#include "base/error.h"
#include "base/log.h"

#if DANCEFORMER_HAVE_SOXR
#include <soxr.h>
#else
#include <samplerate.h>
#endif

namespace df::audio {

namespace {

constexpr const char* kFormats = "WAV, FLAC, OGG/Vorbis, Opus, MP3";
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

}  // namespace

Audio load_audio(const std::filesystem::path& path, double target_rate_hz, double max_duration_s) {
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

  SF_INFO info{};
  std::unique_ptr<SNDFILE, SndfileCloser> f(sf_open(src.c_str(), SFM_READ, &info));
  if (!f) {
    // sf_strerror(nullptr) is libsndfile's last error, which for some broken files is off the
    // mark (a 300-byte MP3 stump reads "File does not exist or is not a regular file"): quote it
    // as libsndfile's, after our own description.
    throw input_error(src, ": not a supported audio file, or a truncated / corrupt one (libsndfile: ",
                      sf_strerror(nullptr), "; supported: ", kFormats, ")");
  }
  if (info.channels < 1 || info.samplerate < 1) {
    throw input_error(src, ": bad audio header (", info.channels, " channels, ", info.samplerate, " Hz)");
  }
  if (info.channels > 256) throw input_error(src, ": ", info.channels, " channels is more than the 256 supported");
  const double in_rate = info.samplerate;
  const double ratio = target_rate_hz / in_rate;
  if (ratio > 256.0 || ratio < 1.0 / 256.0) {
    throw input_error(src, ": sample rate ", info.samplerate, " Hz cannot be resampled to ", target_rate_hz,
                      " Hz (ratio beyond 1:256)");
  }
  if (info.frames > 0 && info.frames != SF_COUNT_MAX && info.frames / in_rate > max_duration_s) {
    throw input_error(src, ": ", info.frames / in_rate, " s of audio is longer than the ", max_duration_s,
                      " s supported");
  }

  Audio a;
  a.source = src;
  a.sample_rate_hz = target_rate_hz;
  a.source_rate_hz = in_rate;
  const bool resample = info.samplerate != static_cast<int>(std::lround(target_rate_hz)) ||
                        std::abs(in_rate - target_rate_hz) > 1e-9;
  if (info.frames > 0 && info.frames != SF_COUNT_MAX) {
    a.samples.reserve(static_cast<std::size_t>(std::ceil(static_cast<double>(info.frames) * ratio)) + 4096);
  }
  std::unique_ptr<Resampler> rs;
  if (resample) rs = std::make_unique<Resampler>(in_rate, target_rate_hz, src);

  const int ch = info.channels;
  std::vector<float> inter(static_cast<std::size_t>(kChunkFrames) * ch), mono(kChunkFrames);
  sf_count_t total = 0;
  const double max_frames = max_duration_s * in_rate;
  while (true) {
    const sf_count_t got = sf_readf_float(f.get(), inter.data(), kChunkFrames);
    if (got <= 0) break;
    for (sf_count_t i = 0; i < got; ++i) {
      // ref: librosa.to_mono = mean over channels
      const float* fr = inter.data() + i * ch;
      float s = 0.0f;
      for (int c = 0; c < ch; ++c) s += fr[c];
      s /= static_cast<float>(ch);
      if (!std::isfinite(s)) s = 0.0f;  // a float file with NaN / Inf samples
      mono[i] = std::clamp(s, -1.0f, 1.0f);
    }
    total += got;
    if (static_cast<double>(total) > max_frames) {
      throw input_error(src, ": longer than the ", max_duration_s, " s supported");
    }
    if (rs) {
      rs->push(mono.data(), static_cast<std::size_t>(got), false, a.samples);
    } else {
      a.samples.insert(a.samples.end(), mono.begin(), mono.begin() + got);
    }
  }
  const int err = sf_error(f.get());
  if (total == 0) {
    throw input_error(src, ": no audio could be decoded (", err ? sf_error_number(err) : "no samples",
                      "; supported: ", kFormats, ")");
  }
  if (err) {
    log_warn(src, ": decoding stopped early (", sf_error_number(err), "); using the first ", total / in_rate, " s");
  } else if (shorter_than_header(f.get(), info, total)) {
    log_warn(src, ": the file is shorter than its header says (truncated?); using the ", total / in_rate,
             " s it holds");
  }
  if (rs) {
    rs->push(nullptr, 0, true, a.samples);
    // ref: librosa 0.10 resample: output length ceil(n * ratio) (fix_length pads / trims)
    const std::size_t want = static_cast<std::size_t>(std::ceil(static_cast<double>(total) * ratio));
    a.samples.resize(want, 0.0f);
  }
  // Only give back a large slack: shrink_to_fit copies, which would double the peak memory.
  if (a.samples.capacity() > a.samples.size() + a.samples.size() / 8 + 65536) a.samples.shrink_to_fit();
  a.duration_s = static_cast<double>(total) / in_rate;
  return a;
}

}  // namespace df::audio
