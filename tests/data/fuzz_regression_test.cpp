// Regression tests of the fuzzing campaign (docs/HARDENING.md): every input under
// tests/fixtures/fuzz_regressions/ made a parser fail other than by df::Error (a crash, a
// sanitizer report or another exception). The file name's prefix names the fuzz target
// ("json_motion-...", "phantomdance-...", "bvh-...", "aist-...", "dwm-...", "dataset-...",
// "audio_decode-...", "model_file-..."); each input is fed to the parser as that target feeds
// it, and must now be refused with a df::Error. (In test_data: it links every parser.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <span>

#include "audio/audio.h"
#include "base/crc32.h"
#include "base/error.h"
#include "base/file.h"
#include "data/dataset.h"
#include "data/dwm.h"
#include "io/formats.h"
#include "model/model_file.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace {

void write_bytes(const fs::path& p, const std::uint8_t* data, std::size_t n) {
  std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(n));
}

// As fuzz/<target>_fuzz.cpp passes the bytes to its parser.
void feed(const std::string& target, const std::vector<std::uint8_t>& b, const fs::path& tmp) {
  const std::string text(b.begin(), b.end());
  if (target == "json_motion") {
    df::io::parse_json_motion(text, "regression.json");
  } else if (target == "phantomdance") {
    df::io::parse_phantomdance(text, "regression.json");
  } else if (target == "bvh") {
    df::io::parse_bvh(text, "regression.bvh");
  } else if (target == "aist") {
    df::io::parse_aist(std::span<const std::uint8_t>(b.data(), b.size()), "regression.pkl");
  } else if (target == "audio_decode") {
    write_bytes(tmp / "input.audio", b.data(), b.size());
    df::audio::load_audio(tmp / "input.audio");
  } else if (target == "dwm") {
    const fs::path dir = tmp / "DANCE_R_1";
    fs::create_directories(dir);
    write_bytes(dir / "audio.mp3", nullptr, 0);
    const auto nul = std::find(b.begin(), b.end(), std::uint8_t{0});
    const std::size_t split = nul == b.end() ? 0 : static_cast<std::size_t>(nul - b.begin());
    const std::size_t skel = nul == b.end() ? 0 : split + 1;
    write_bytes(dir / "config.json", b.data(), split);
    write_bytes(dir / "skeletons.json", b.data() + skel, b.size() - skel);
    const auto seq = df::data::read_dwm_sequence(dir);
    df::data::evaluate_retarget(seq, df::data::retarget_dwm(seq));
  } else if (target == "dataset") {
    std::string file;
    if (!b.empty() && b[0] == 'D') {
      file = text;
    } else {
      const std::uint64_t n = b.empty() ? 0 : b.size() - 1;
      const std::uint8_t* payload = b.empty() ? b.data() : b.data() + 1;
      file.assign(df::data::kDatasetMagic, sizeof(df::data::kDatasetMagic));
      const std::uint32_t version = df::data::kDatasetVersion;
      file.append(reinterpret_cast<const char*>(&version), 4);
      file.append(reinterpret_cast<const char*>(&n), 8);
      file.append(reinterpret_cast<const char*>(payload), n);
      const std::uint64_t sum = df::data::fnv1a64(payload, n);
      file.append(reinterpret_cast<const char*>(&sum), 8);
    }
    write_bytes(tmp / "input.dfdata", reinterpret_cast<const std::uint8_t*>(file.data()), file.size());
    df::data::load_dataset(tmp / "input.dfdata");
  } else if (target == "model_file") {
    std::vector<std::uint8_t> file = b;  // the harness's CRC fix-up (fuzz/model_file_fuzz.cpp)
    if (file.size() >= 8) {
      const std::uint32_t crc = df::crc32(file.data(), file.size() - 4);
      std::memcpy(file.data() + file.size() - 4, &crc, 4);
    }
    df::model::model_file_from_bytes(file, "regression.dfm");
  } else {
    FAIL() << "unknown fuzz target prefix '" << target << "'";
  }
}

}  // namespace

TEST(fuzz_regression_test, every_recorded_crash_is_now_a_df_error) {
  const fs::path dir = df::test::source_dir() / "tests/fixtures/fuzz_regressions";
  ASSERT_TRUE(fs::is_directory(dir)) << dir;
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string name = e.path().filename().string();
    const auto dash = name.find('-');
    ASSERT_NE(dash, std::string::npos) << name << ": expected <target>-<what>";
    df::test::TempDir tmp;
    const auto bytes = df::read_file_bytes(e.path());
    bool refused = false;
    try {
      feed(name.substr(0, dash), bytes, tmp.path());
    } catch (const df::Error& err) {
      refused = true;
      EXPECT_NE(std::string(err.what()), "") << name;
    } catch (const std::exception& other) {
      ADD_FAILURE() << name << ": not a df::Error: " << other.what();
      refused = true;
    }
    EXPECT_TRUE(refused) << name << ": accepted (each regression input is malformed)";
    ++n;
  }
  EXPECT_GE(n, 2);
}
