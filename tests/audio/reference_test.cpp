// The audio front end against librosa's regression fixtures of the original MATLAB code
// (../shared/data/beats/librosa_matlab_ref, README there): filterbanks, unit conversions, STFT,
// onset envelope from the reference mel spectrogram, tempo.
//
// Tolerances (np.allclose style, |ours - ref| <= atol + rtol |ref|):
//   mel / chroma filterbanks, conversions: rtol 1e-5, atol 1e-8 (np.allclose defaults; the
//     weights are float32 like librosa's)
//   STFT (float32 FFT like librosa's complex64): atol 2e-6 * max|D| of the file, rtol 1e-4
//   onset envelope (float32): rtol 1e-4, atol 1e-4 (values up to ~20)
//   tempo: within 1 % of 115.38 or 57.69 BPM (from the reference envelope and from the audio)
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "audio/audio.h"
#include "audio/beats.h"
#include "audio/chroma.h"
#include "audio/mel.h"
#include "audio/onset.h"
#include "audio/stft.h"
#include "test_util.h"

namespace df::audio {
namespace {

const char* kRef = "beats/librosa_matlab_ref";

std::filesystem::path ref_dir() { return test::shared_data_dir() / kRef; }

nlohmann::json load_json(const std::filesystem::path& p) {
  std::ifstream in(p);
  EXPECT_TRUE(in) << p;
  return nlohmann::json::parse(in);
}

std::vector<double> arr(const nlohmann::json& j, const char* key = "data") {
  if (j.is_number()) return {j.get<double>()};
  return j.at(key).get<std::vector<double>>();
}

double num(const nlohmann::json& j) {
  if (j.is_number()) return j.get<double>();
  return j.at("data").at(0).get<double>();
}

std::string sci(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

bool allclose(double a, double b, double rtol, double atol) { return std::abs(a - b) <= atol + rtol * std::abs(b); }

std::vector<std::filesystem::path> files(const std::string& prefix) {
  std::vector<std::filesystem::path> out;
  for (const auto& e : std::filesystem::directory_iterator(ref_dir())) {
    const std::string n = e.path().filename().string();
    if (n.rfind(prefix, 0) == 0 && e.path().extension() == ".json") out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(LibrosaReference, UnitConversions) {
  DF_REQUIRE_SHARED_DATA(kRef);
  int checked = 0;
  for (const auto& p : files("feature-hz_to_mel-")) {
    const auto j = load_json(p);
    const auto f = arr(j["f"]), r = arr(j["result"]);
    const bool htk = num(j["htk"]) != 0;
    for (std::size_t i = 0; i < f.size(); ++i, ++checked) EXPECT_TRUE(allclose(hz_to_mel(f[i], htk), r[i], 1e-5, 1e-8)) << p << " " << f[i];
  }
  for (const auto& p : files("feature-mel_to_hz-")) {
    const auto j = load_json(p);
    const auto f = arr(j["f"]), r = arr(j["result"]);
    const bool htk = num(j["htk"]) != 0;
    for (std::size_t i = 0; i < f.size(); ++i, ++checked) EXPECT_TRUE(allclose(mel_to_hz(f[i], htk), r[i], 1e-5, 1e-8)) << p << " " << f[i];
  }
  for (const auto& p : files("feature-hz_to_octs-")) {
    const auto j = load_json(p);
    const auto f = arr(j["f"]), r = arr(j["result"]);
    for (std::size_t i = 0; i < f.size(); ++i, ++checked) EXPECT_TRUE(allclose(hz_to_octs(f[i]), r[i], 1e-5, 1e-8)) << p << " " << f[i];
  }
  EXPECT_GT(checked, 40);
}

void check_filterbank(const Filterbank& fb, const nlohmann::json& wts, const std::string& what, double& max_err) {
  const auto shape = wts["shape"].get<std::vector<int>>();
  const auto data = arr(wts);
  ASSERT_EQ(shape[0], fb.rows) << what;
  ASSERT_EQ(shape[1] / 2 + 1, fb.cols) << what;
  // librosa keeps the non-negative frequencies; the MATLAB matrix has n_fft columns (the rest 0).
  for (int r = 0; r < shape[0]; ++r) {
    for (int c = 0; c < shape[1]; ++c) {
      const double ref = data[static_cast<std::size_t>(r) * shape[1] + c];
      const double ours = c < fb.cols ? fb.at(r, c) : 0.0;
      max_err = std::max(max_err, std::abs(ours - ref));
      ASSERT_TRUE(allclose(ours, ref, 1e-5, 1e-8)) << what << " row " << r << " col " << c << ": " << ours << " vs " << ref;
    }
  }
}

TEST(LibrosaReference, MelFilterbanksSlaneyAndHtk) {
  DF_REQUIRE_SHARED_DATA(kRef);
  const auto fs = files("feature-melfb-");
  ASSERT_EQ(fs.size(), 144u);
  double max_err = 0;
  int htk_count = 0;
  for (const auto& p : fs) {
    const auto j = load_json(p);
    const bool htk = num(j["htk"]) != 0;
    htk_count += htk;
    const Filterbank fb = mel_filterbank(num(j["sr"]), static_cast<int>(num(j["nfft"])), static_cast<int>(num(j["nfilts"])),
                                         num(j["fmin"]), num(j["fmax"]), htk, true);
    check_filterbank(fb, j["wts"], p.filename().string(), max_err);
  }
  EXPECT_GT(htk_count, 0);
  EXPECT_LT(htk_count, 144);
  RecordProperty("max_abs_error", sci(max_err));
  // norm=None variant
  const auto j = load_json(ref_dir() / "feature-melfbnorm-002.json");
  const Filterbank fb = mel_filterbank(num(j["sr"]), static_cast<int>(num(j["nfft"])), static_cast<int>(num(j["nfilts"])),
                                       num(j["fmin"]), num(j["fmax"]), num(j["htk"]) != 0, false);
  check_filterbank(fb, j["wts"], "feature-melfbnorm-002", max_err);
}

TEST(LibrosaReference, ChromaFilterbanks) {
  DF_REQUIRE_SHARED_DATA(kRef);
  const auto fs = files("feature-chromafb-");
  ASSERT_EQ(fs.size(), 96u);
  double max_err = 0;
  for (const auto& p : fs) {
    const auto j = load_json(p);
    const double nchroma = num(j["nchroma"]);
    // ref: librosa tests/test_filters.py test_chromafb: tuning from A440, octwidth 0 -> None,
    //   base_c=False
    const double tuning = nchroma * (std::log2(num(j["a440"])) - std::log2(440.0));
    const double ow = num(j["octwidth"]);
    const Filterbank fb = chroma_filterbank(num(j["sr"]), static_cast<int>(num(j["nfft"])), static_cast<int>(nchroma), tuning,
                                            num(j["ctroct"]), ow == 0 ? std::nullopt : std::optional<double>(ow), false);
    check_filterbank(fb, j["wts"], p.filename().string(), max_err);
  }
  RecordProperty("max_abs_error", sci(max_err));
}

TEST(LibrosaReference, StftOfTest1) {
  DF_REQUIRE_SHARED_DATA(kRef);
  // ref: librosa tests test_stft: librosa.load(sr=None, mono=True), center=False,
  //   window ones (hann_w 0) or Hann(hann_w); compare with the conjugate of the MATLAB D.
  const Audio a = load_audio(ref_dir() / "test1_22050.wav", 22050.0);
  ASSERT_EQ(a.sample_rate_hz, 22050.0);
  for (const char* name : {"core-stft-005.json", "core-stft-006.json"}) {
    const auto j = load_json(ref_dir() / name);
    const int n_fft = static_cast<int>(num(j["nfft"]));
    const int hop = static_cast<int>(num(j["hop_length"]));
    const int hann_w = static_cast<int>(num(j["hann_w"]));
    ASSERT_TRUE(hann_w == 0 || hann_w == n_fft);
    std::vector<float> window = hann_w == 0 ? std::vector<float>(n_fft, 1.0f) : hann_window(n_fft, true);
    const ComplexSpectrogram s = stft(a.samples, n_fft, hop, false, window);
    const auto shape = j["D"]["shape"].get<std::vector<int>>();
    const auto re = arr(j["D"], "real"), im = arr(j["D"], "imag");
    ASSERT_EQ(shape[0], s.bins);
    ASSERT_EQ(static_cast<std::size_t>(shape[1]), s.frames);
    double peak = 0;
    for (std::size_t i = 0; i < re.size(); ++i) peak = std::max(peak, std::hypot(re[i], im[i]));
    double max_err = 0;
    for (std::size_t i = 0; i < re.size(); ++i) {
      const double dr = s.re[i] - re[i], di = s.im[i] - (-im[i]);
      const double err = std::hypot(dr, di);
      max_err = std::max(max_err, err);
      ASSERT_LE(err, 2e-6 * peak + 1e-4 * std::hypot(re[i], im[i])) << name << " element " << i;
    }
    RecordProperty(std::string(name) + "_max_abs_error", sci(max_err));
    RecordProperty(std::string(name) + "_peak", std::to_string(peak));
  }
}

std::vector<double> read_numbers(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::vector<double> v;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    double x;
    while (ls >> x) v.push_back(x);
  }
  return v;
}

TEST(LibrosaReference, OnsetEnvelopeFromReferenceMelSpectrogram) {
  DF_REQUIRE_SHARED_DATA(kRef);
  // ref: librosa tests test_onset_strength: onset_strength(S=D, lag=1, max_size=1, center=False,
  //   detrend=True, aggregate=np.mean); output[1:] == onsetenv
  const std::vector<double> mel = read_numbers(ref_dir() / "beat-onset-000.melspec_db.txt");
  const std::vector<double> expect = read_numbers(ref_dir() / "beat-beat-000.onsetenv.txt");
  const int bands = 40;
  ASSERT_EQ(mel.size() % bands, 0u);
  const std::size_t frames = mel.size() / bands;
  ASSERT_EQ(frames, 7542u);
  std::vector<float> fm(mel.size());  // bands x frames -> frames x bands
  for (int b = 0; b < bands; ++b) {
    for (std::size_t t = 0; t < frames; ++t) fm[t * bands + b] = static_cast<float>(mel[b * frames + t]);
  }
  OnsetOptions o;
  o.lag = 1;
  o.center = false;
  o.detrend = true;
  o.aggregate = Aggregate::kMean;
  const std::vector<float> env = onset_strength_from_db(fm.data(), frames, bands, o);
  ASSERT_EQ(env.size(), frames);
  ASSERT_EQ(expect.size(), frames - 1);
  double max_err = 0;
  for (std::size_t i = 0; i + 1 < frames; ++i) {
    max_err = std::max(max_err, std::abs(env[i + 1] - expect[i]));
    ASSERT_TRUE(allclose(env[i + 1], expect[i], 1e-4, 1e-4)) << i << ": " << env[i + 1] << " vs " << expect[i];
  }
  RecordProperty("max_abs_error", sci(max_err));
}

bool tempo_ok(double bpm) {
  // ref: beat-tempo-000: 57.69 or 115.38 BPM, within 1 %
  return std::abs(bpm - 115.3846154) <= 0.01 * 115.3846154 || std::abs(bpm - 57.69230769) <= 0.01 * 57.69230769;
}

TEST(LibrosaReference, TempoOfReferenceOnsetEnvelope) {
  DF_REQUIRE_SHARED_DATA(kRef);
  const std::vector<double> env_d = read_numbers(ref_dir() / "beat-beat-000.onsetenv.txt");
  const std::vector<float> env(env_d.begin(), env_d.end());
  const double bpm = estimate_tempo(env, 8000.0, 32);  // librosa's (whole lags)
  EXPECT_TRUE(tempo_ok(bpm)) << "tempo " << bpm;
  TempoOptions refined;
  refined.refine = true;
  const double bpm_refined = estimate_tempo(env, 8000.0, 32, refined);
  EXPECT_TRUE(tempo_ok(bpm_refined)) << "tempo " << bpm_refined;
  RecordProperty("tempo_bpm", std::to_string(bpm));
  RecordProperty("tempo_bpm_refined", std::to_string(bpm_refined));
}

TEST(LibrosaReference, TempoOfTest2Audio) {
  DF_REQUIRE_SHARED_DATA(kRef);
  // The whole pipeline on the audio (resampled 8 kHz -> 22.05 kHz, 128-band onset envelope).
  const Audio a = load_audio(ref_dir() / "test2_8000.wav");
  EXPECT_NEAR(a.duration_s, 30.2, 0.05);
  const BeatResult r = track_beats(a);
  EXPECT_TRUE(tempo_ok(r.tempo_bpm)) << r.tempo_bpm;
  // librosa's whole-lag tempo is quantised to 60 * 22050 / (512 k) BPM: 117.45 (k 22) is the
  // nearest to 115.38, 1.8 % off; the refined tempo (the default) is within 1 %.
  const BeatResult lib = track_beats(a, BeatOptions::librosa());
  EXPECT_NEAR(lib.tempo_bpm, 60.0 * 22050 / (512 * 22), 1e-9);
  RecordProperty("tempo_bpm", std::to_string(r.tempo_bpm));
  RecordProperty("tempo_bpm_librosa", std::to_string(lib.tempo_bpm));
}

}  // namespace
}  // namespace df::audio
