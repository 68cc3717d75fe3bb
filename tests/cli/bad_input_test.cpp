// The bad-input table: every subcommand, run as a user runs it, on a missing, an empty,
// a truncated, a wrong-format and an oversized input and with an unwritable output. Each row
// asserts the exit code, that the message names the offending file (or folder), and that the
// output folder is left empty (no partial file, no temporary file). The rows checked are
// written as markdown to $DANCEFORMER_BUILD_DIR/bad_input_table.md; docs/HARDENING.md carries a
// copy. The per-command tests (tests/cli/*_cli_test.cpp) check the finer messages; this table
// is the same six cases over all commands.
//
// Files: "oversized" inputs are sparse files one byte over the reader's limit (2 GiB + 1 for
// motion, 4 GiB + 1 for the dataset and the model) or, for audio, a WAV whose 8 kHz 8-bit data
// lasts 3 h 1 min (over the 3 h limit); sparse files take no disk space. "Truncated" is the
// first half of a valid file. "Unwritable" is an output path under a regular file (root may
// write into read-only folders, so permissions would not test anything when run as root).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <sstream>

#include "../audio/wav_writer.h"
#include "base/file.h"
#include "io/motion_io.h"
#include "test_util.h"

namespace fs = std::filesystem;
using df::test::CliResult;
using df::test::run_cli;
using df::test::TempDir;

namespace {

struct Row {
  std::string command;                 // the subcommand
  std::string input;                   // which input is bad ("song", "--model", ...)
  std::string bad_case;                // missing / empty / truncated / wrong format / oversized / unwritable output
  std::vector<std::string> args;       // relative to the work folder (the CLI runs there)
  int want_exit = 2;
  std::string names;                   // the path the message must name
  std::string out_dir;                 // must be left empty ("" = none)
  bool allow_empty_log = false;        // train: an empty train.log may stay (see docs/HARDENING.md)
  std::string expect;                  // stderr must contain this too ("" = nothing more)
  int expect_lines = 0;                // stderr must have exactly this many lines (0 = any)
  // filled in by running it
  int got_exit = -1;
  std::string message;                 // first "error:" (else "warning:") line of stderr
  std::string left;                    // files left in out_dir
};

// The line of stderr to show: the first error (else warning) line naming `names`, else the first
// error (else warning, else any) line.
std::string first_message(const std::string& err, const std::string& names) {
  {
    std::istringstream in(err);
    std::string line, warning;
    while (std::getline(in, line)) {
      if (line.find(names) == std::string::npos) continue;
      if (line.rfind("error:", 0) == 0) return line;
      if (warning.empty() && line.rfind("warning:", 0) == 0) warning = line;
    }
    if (!warning.empty()) return warning;
  }
  std::istringstream in(err);
  std::string line, warning, first;
  while (std::getline(in, line)) {
    if (line.rfind("error:", 0) == 0) return line;
    if (first.empty()) first = line;
    if (warning.empty() && line.rfind("warning:", 0) == 0 && line.find("BC and BAS") == std::string::npos)
      warning = line;
  }
  return warning.empty() ? first : warning;  // CLI11's own usage errors have no "error:" prefix
}

std::string md_escape(std::string s) {
  std::string o;
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '|') o += "\\|";
    else if (c == '`') o += '\'';
    else if (u < 0x20 || u >= 0x7f) o += '?';  // bytes of a binary file quoted in a message
    else o += c;
  }
  if (o.size() > 150) o = o.substr(0, 147) + "...";
  return o;
}

class BadInputTable : public ::testing::Test {
 protected:
  TempDir tmp;
  fs::path work = tmp.path();

  void SetUp() override {
    fs::create_directories(work / "in");
    df::test::write_text(work / "notdir", "a regular file, so notdir/x cannot be created\n");
    const int sr = 22050;
    df::test::write_wav16(work / "in/song.wav",
                          df::test::click_track(6.0, sr, df::test::grid(0.25, 0.5, 5.9), 0.05), sr, 1);
    std::string beats;
    for (double t = 0.5; t < 3.6; t += 0.5) beats += std::to_string(t) + "\n";
    df::test::write_text(work / "in/beats.txt", beats);
    fs::copy_file(df::test::source_dir() / "samples/example_motion.json", work / "in/motion.json");
    // A (bvh, wav) pair folder for prepare and a prepared dataset for train.
    fs::create_directories(work / "pairs");
    df::io::write_motion(work / "pairs/one.bvh", df::io::read_motion(work / "in/motion.json"));
    fs::copy_file(work / "in/song.wav", work / "pairs/one.wav");
    df::test::write_text(work / "in/split.json", R"({"train": ["one"], "val": []})");
  }

  // A copy of `good` cut to half its size.
  void truncated(const fs::path& good, const fs::path& dst) {
    const auto bytes = df::read_file_bytes(good);
    std::ofstream(dst, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()),
                                               static_cast<std::streamsize>(bytes.size() / 2));
  }
  void empty(const fs::path& dst) { std::ofstream(dst, std::ios::binary); }
  void sparse(const fs::path& dst, std::uint64_t size) {
    empty(dst);
    fs::resize_file(dst, size);
  }
  // 8 kHz 8-bit mono WAV of 3 h 1 min (sparse): over load_audio's 3 h limit.
  void long_wav(const fs::path& dst) {
    const std::uint32_t rate = 8000, n = rate * (3 * 3600 + 60);
    std::string h = "RIFF";
    auto u32 = [&](std::uint32_t v) { h.append(reinterpret_cast<const char*>(&v), 4); };
    auto u16 = [&](std::uint16_t v) { h.append(reinterpret_cast<const char*>(&v), 2); };
    u32(36 + n);
    h += "WAVEfmt ";
    u32(16), u16(1), u16(1), u32(rate), u32(rate), u16(1), u16(8);
    h += "data";
    u32(n);
    std::ofstream(dst, std::ios::binary).write(h.data(), static_cast<std::streamsize>(h.size()));
    fs::resize_file(dst, 44 + static_cast<std::uint64_t>(n));
  }

  // An unknown subcommand's --help prints the main help (exit 0): look for its own usage line.
  bool have(const std::string& command) {
    const auto r = run_cli({command, "--help"});
    return r.exit_code == 0 && r.out.find("danceformer " + command + " ") != std::string::npos;
  }

  std::string fresh_out(int i) {
    const std::string d = "out" + std::to_string(i);
    fs::create_directories(work / d);
    return d;
  }

  std::vector<Row> rows;

  void add(std::string command, std::string input, std::string bad_case, std::vector<std::string> args, int want_exit,
           std::string names, std::string out_dir = "", bool allow_empty_log = false) {
    Row r;
    r.command = std::move(command), r.input = std::move(input), r.bad_case = std::move(bad_case);
    r.args = std::move(args), r.want_exit = want_exit, r.names = std::move(names), r.out_dir = std::move(out_dir);
    r.allow_empty_log = allow_empty_log;
    rows.push_back(std::move(r));
  }
};

TEST_F(BadInputTable, every_command_refuses_bad_input_clearly_and_leaves_no_output) {
  const std::uint64_t kMotionLimit = 1ull << 31, kBinaryLimit = 4ull << 30;
  // generate is in every build (Torch-free runtime); train and bench need danceformer-torch.
  const bool torch = have("train") && have("bench");
  int n = 0;

  // The bad audio files, shared by beats, features and generate.
  empty(work / "in/empty.wav");
  truncated(work / "in/song.wav", work / "in/truncated.wav");
  fs::copy_file(work / "in/motion.json", work / "in/motion_as.wav");
  long_wav(work / "in/long.wav");
  // Bad motion files (convert, fit).
  empty(work / "in/empty.json");
  truncated(work / "in/motion.json", work / "in/truncated.json");
  fs::copy_file(work / "in/song.wav", work / "in/song_as.json");
  sparse(work / "in/huge.json", kMotionLimit + 1);

  struct AudioCase {
    const char* name;
    const char* file;
    int exit;
  };
  // A truncated WAV decodes to the part it holds, with a warning naming the file (exit 0).
  const AudioCase audio_cases[] = {{"missing", "in/missing.wav", 2}, {"empty", "in/empty.wav", 2},
                                   {"truncated", "in/truncated.wav", 0}, {"wrong format", "in/motion_as.wav", 2},
                                   {"oversized", "in/long.wav", 2}};
  for (const auto& c : audio_cases) {
    std::string o = fresh_out(n++);
    add("beats", "song", c.name, {"beats", c.file, "-o", o + "/beats.txt"}, c.exit, c.file, c.exit ? o : "");
    o = fresh_out(n++);
    add("features", "song", c.name, {"features", c.file, "-o", o + "/f.json"}, c.exit, c.file, c.exit ? o : "");
  }
  add("beats", "-o", "unwritable output", {"beats", "in/song.wav", "-o", "notdir/beats.txt"}, 4, "notdir/beats.txt");

  // What libsndfile cannot open or stops in is decoded whole through FFmpeg (the
  // duration on the tempo line is the song's, 40 s, with no warning); a cut-short file is used
  // with a warning that says how much decoded; a text file named .mp3 is one line; an 8 kHz
  // WAV tracks at its tempo (150 BPM, not half). Fixtures made with the ffmpeg CLI.
  if (df::test::have_program("ffmpeg")) {
    df::test::write_click_wav(work / "in/long_clicks.wav", 40.0, 0.4);
    const std::pair<const char*, const char*> whole[] = {{"m4a", "M4A/AAC"}, {"opus", "Opus"}};
    for (const auto& [ext, name] : whole) {
      const std::string f = std::string("in/song.") + ext;
      df::test::run_program({"ffmpeg", "-v", "error", "-y", "-i", (work / "in/long_clicks.wav").string(), (work / f).string()});
      add("beats", "song", std::string(name) + " (FFmpeg)", {"beats", f, "-o", "/dev/null"}, 0, "s of audio");
      rows.back().expect = "beats, 40.0";
      rows.back().expect_lines = 1;
    }
    for (const char* ext : {"ogg", "mp3"}) {
      const std::string full = std::string("in/full.") + ext, cut = std::string("in/cut.") + ext;
      df::test::run_program({"ffmpeg", "-v", "error", "-y", "-i", (work / "in/long_clicks.wav").string(), (work / full).string()});
      truncated(work / full, work / cut);
      add("beats", "song", std::string("cut short (") + ext + ")", {"beats", cut, "-o", "/dev/null"}, 0, cut);
      rows.back().expect = "truncated?";
      rows.back().expect_lines = 2;  // the warning and the tempo line
    }
    df::test::write_text(work / "in/notes.mp3", "# Notes\nA text file renamed .mp3 by mistake.\n");
    add("beats", "song", "text named .mp3", {"beats", "in/notes.mp3", "-o", "/dev/null"}, 2, "in/notes.mp3");
    rows.back().expect = "a text file, not audio";
    rows.back().expect_lines = 1;
    df::test::run_program({"ffmpeg", "-v", "error", "-y", "-i", (df::test::source_dir() / "samples/sectoid_metal_madness_excerpt.ogg").string(),
                           "-ar", "8000", "-ac", "1", (work / "in/song_8k.wav").string()});
    add("beats", "song", "8 kHz WAV (150 BPM)", {"beats", "in/song_8k.wav", "-o", "/dev/null"}, 0, "tempo: 150.");
  }
  add("features", "-o", "unwritable output", {"features", "in/song.wav", "-o", "notdir/f.json"}, 4, "notdir/f.json");
  {
    empty(work / "in/empty.txt");
    fs::copy_file(work / "in/song.wav", work / "in/song_as.txt");
    std::string o = fresh_out(n++);
    add("features", "--beats", "empty", {"features", "in/song.wav", "--beats", "in/empty.txt", "-o", o + "/f.json"},
         2, "in/empty.txt", o);
    o = fresh_out(n++);
    add("features", "--beats", "wrong format",
         {"features", "in/song.wav", "--beats", "in/song_as.txt", "-o", o + "/f.json"}, 2, "in/song_as.txt", o);
  }

  struct MotionCase {
    const char* name;
    const char* file;
  };
  const MotionCase motion_cases[] = {{"missing", "in/missing.json"}, {"empty", "in/empty.json"},
                                     {"truncated", "in/truncated.json"}, {"wrong format", "in/song_as.json"},
                                     {"oversized", "in/huge.json"}};
  for (const auto& c : motion_cases) {
    std::string o = fresh_out(n++);
    add("convert", "IN", c.name, {"convert", c.file, o + "/m.glb"}, 2, c.file, o);
    o = fresh_out(n++);
    add("fit", "motion", c.name, {"fit", c.file, "--beats", "in/beats.txt", "-o", o + "/c.json"}, 2, c.file, o);
  }
  add("convert", "OUT", "unwritable output", {"convert", "in/motion.json", "notdir/m.glb"}, 4, "notdir/m.glb");
  add("fit", "-o", "unwritable output", {"fit", "in/motion.json", "--beats", "in/beats.txt", "-o", "notdir/c.json"},
       4, "notdir/c.json");

  // prepare: the pair's motion file is the bad one (the pair is skipped with a warning naming
  // it, then nothing is left to prepare).
  {
    auto pair_with = [&](const std::string& name, const std::function<void(const fs::path&)>& make_bvh) {
      const fs::path d = work / ("pairs_" + name);
      fs::create_directories(d);
      fs::copy_file(work / "in/song.wav", d / "one.wav");
      make_bvh(d / "one.bvh");
      return "pairs_" + name;
    };
    std::string o = fresh_out(n++);
    add("prepare", "dir", "missing", {"prepare", "--format", "bvh", "in/missing_dir", "-o", o + "/set.dfdata"}, 2,
         "in/missing_dir", o);
    const std::string e = pair_with("empty", [&](const fs::path& p) { empty(p); });
    o = fresh_out(n++);
    add("prepare", "pair motion", "empty", {"prepare", "--format", "bvh", e, "-o", o + "/set.dfdata"}, 2,
         e + "/one.bvh", o);
    const std::string t = pair_with("truncated", [&](const fs::path& p) { truncated(work / "pairs/one.bvh", p); });
    o = fresh_out(n++);
    add("prepare", "pair motion", "truncated", {"prepare", "--format", "bvh", t, "-o", o + "/set.dfdata"}, 2,
         t + "/one.bvh", o);
    const std::string w = pair_with("wrong", [&](const fs::path& p) { fs::copy_file(work / "in/song.wav", p); });
    o = fresh_out(n++);
    add("prepare", "pair motion", "wrong format", {"prepare", "--format", "bvh", w, "-o", o + "/set.dfdata"}, 2,
         w + "/one.bvh", o);
    const std::string h = pair_with("huge", [&](const fs::path& p) { sparse(p, kMotionLimit + 1); });
    o = fresh_out(n++);
    add("prepare", "pair motion", "oversized", {"prepare", "--format", "bvh", h, "-o", o + "/set.dfdata"}, 2,
         h + "/one.bvh", o);
    add("prepare", "-o", "unwritable output", {"prepare", "--format", "bvh", "pairs", "-o", "notdir/set.dfdata"}, 4,
         "notdir/set.dfdata");
  }

  // evaluate: the generated folder's one motion is the bad one.
  {
    fs::create_directories(work / "ref");
    fs::copy_file(work / "in/motion.json", work / "ref/a.json");
    auto gen_with = [&](const std::string& name, const fs::path& src) {
      const fs::path d = work / ("gen_" + name);
      fs::create_directories(d);
      if (name == "oversized") sparse(d / "a.json", kMotionLimit + 1);
      else fs::copy_file(work / src, d / "a.json");
      return "gen_" + name;
    };
    std::string o = fresh_out(n++);
    add("evaluate", "--generated", "missing",
         {"evaluate", "--generated", "in/missing_dir", "--reference", "ref", "--json", o + "/e.json"}, 2,
         "in/missing_dir", o);
    const std::pair<const char*, const char*> cases[] = {
        {"empty", "in/empty.json"}, {"truncated", "in/truncated.json"}, {"wrong format", "in/song_as.json"},
        {"oversized", ""}};
    for (const auto& [name, src] : cases) {
      const std::string g = gen_with(name == std::string("wrong format") ? "wrong" : name, src);
      o = fresh_out(n++);
      add("evaluate", "--generated", name, {"evaluate", "--generated", g, "--reference", "ref", "--json", o + "/e.json"},
           2, g + "/a.json", o);
    }
    fs::create_directories(work / "gen_good");
    fs::copy_file(work / "in/motion.json", work / "gen_good/a.json");
    add("evaluate", "--json", "unwritable output",
         {"evaluate", "--generated", "gen_good", "--reference", "ref", "--json", "notdir/e.json"}, 4, "notdir/e.json");
  }

  {
    // A random-initialised tiny model and a prepared one-pair dataset (the valid inputs).
    auto made = run_cli({"generate", "--make-model", "in/tiny.dfm", "--make-size", "tiny"}, work);
    ASSERT_EQ(made.exit_code, 0) << made.err;
    auto prep = run_cli({"prepare", "--format", "bvh", "pairs", "--split", "in/split.json", "-o", "in/set.dfdata"}, work);
    ASSERT_EQ(prep.exit_code, 0) << prep.err;
    empty(work / "in/empty.dfm");
    truncated(work / "in/tiny.dfm", work / "in/truncated.dfm");
    fs::copy_file(work / "in/motion.json", work / "in/motion_as.dfm");
    sparse(work / "in/huge.dfm", kBinaryLimit + 1);
    empty(work / "in/empty.dfdata");
    truncated(work / "in/set.dfdata", work / "in/truncated.dfdata");
    fs::copy_file(work / "in/motion.json", work / "in/motion_as.dfdata");
    sparse(work / "in/huge.dfdata", kBinaryLimit + 1);

    // generate: a bad model is a model error (3), a bad song an input error (2).
    const std::pair<const char*, const char*> models[] = {{"missing", "in/missing.dfm"}, {"empty", "in/empty.dfm"},
                                                          {"truncated", "in/truncated.dfm"},
                                                          {"wrong format", "in/motion_as.dfm"},
                                                          {"oversized", "in/huge.dfm"}};
    for (const auto& [name, file] : models) {
      const std::string o = fresh_out(n++);
      add("generate", "--model", name, {"generate", "in/song.wav", "--model", file, "-o", o + "/d.glb"}, 3, file, o);
    }
    for (const auto& c : audio_cases) {
      const std::string o = fresh_out(n++);
      add("generate", "song", c.name, {"generate", c.file, "--model", "in/tiny.dfm", "-o", o + "/d.glb"}, c.exit,
           c.file, c.exit ? o : "");
    }
    add("generate", "-o", "unwritable output", {"generate", "in/song.wav", "--model", "in/tiny.dfm", "-o", "notdir/d.glb"},
         4, "notdir/d.glb");

  }
  if (torch) {
    // train: the dataset (refused before the output folder is made: nothing may be left).
    const std::pair<const char*, const char*> sets[] = {{"missing", "in/missing.dfdata"}, {"empty", "in/empty.dfdata"},
                                                        {"truncated", "in/truncated.dfdata"},
                                                        {"wrong format", "in/motion_as.dfdata"},
                                                        {"oversized", "in/huge.dfdata"}};
    for (const auto& [name, file] : sets) {
      const std::string o = fresh_out(n++);
      add("train", "--data", name, {"train", "--data", file, "--out", o + "/run", "--size", "tiny", "--steps", "2"}, 2,
          file, o + "/run");
    }
    add("train", "--out", "unwritable output",
         {"train", "--data", "in/set.dfdata", "--out", "notdir/run", "--size", "tiny", "--steps", "2"}, 4, "notdir/run");

    // bench reads no file and writes only to stdout: its bad input is a bad option value.
    add("bench", "--beats", "out of range", {"bench", "model", "--size", "tiny", "--beats", "1"}, 1, "--beats");
    add("bench", "--size", "unknown", {"bench", "model", "--size", "huge"}, 1, "--size");
  }

  for (auto& r : rows) {
    const CliResult res = run_cli(r.args, work);
    r.got_exit = res.exit_code;
    r.message = first_message(res.err, r.names);
    if (!r.out_dir.empty() && fs::exists(work / r.out_dir)) {
      for (const auto& e : fs::directory_iterator(work / r.out_dir)) {
        const std::string name = e.path().filename().string();
        if (r.allow_empty_log && name == "train.log" && fs::file_size(e.path()) == 0) {
          r.left += (r.left.empty() ? "" : ", ") + std::string("(empty train.log)");
          continue;
        }
        r.left += (r.left.empty() ? "" : ", ") + name + " [!]";
      }
    }
    const std::string what = r.command + " " + r.input + " " + r.bad_case + ": danceformer";
    std::string cmd;
    for (const auto& a : r.args) cmd += " " + a;
    EXPECT_EQ(r.got_exit, r.want_exit) << what << cmd << "\n" << res.err;
    EXPECT_NE(res.err.find(r.names), std::string::npos) << what << cmd << ": the message does not name " << r.names
                                                        << "\n" << res.err;
    EXPECT_EQ(r.left.find("[!]"), std::string::npos) << what << cmd << ": left " << r.left;
    if (!r.expect.empty()) {
      EXPECT_NE(res.err.find(r.expect), std::string::npos) << what << cmd << "\n" << res.err;
    }
    if (r.expect_lines > 0) {
      EXPECT_EQ(std::count(res.err.begin(), res.err.end(), '\n'), r.expect_lines) << what << cmd << "\n" << res.err;
    }
    if (r.want_exit != 0) {
      EXPECT_FALSE(r.message.empty()) << what << cmd << ": no error line\n" << res.err;
    }
  }

  // The table, as docs/HARDENING.md shows it.
  std::ostringstream md;
  md << "| command | bad input | case | exit | message (the stderr line naming the file) | output left |\n"
     << "|---|---|---|---|---|---|\n";
  for (const auto& r : rows) {
    md << "| " << r.command << " | " << md_escape(r.input) << " | " << r.bad_case << " | " << r.got_exit
       << (r.got_exit == r.want_exit ? "" : " (want " + std::to_string(r.want_exit) + ")") << " | `"
       << md_escape(r.message) << "` | " << (r.out_dir.empty() ? "-" : r.left.empty() ? "nothing" : md_escape(r.left))
       << " |\n";
  }
  if (!torch) md << "\nThis build has no LibTorch: train and bench are not in the table.\n";
  const char* build = std::getenv("DANCEFORMER_BUILD_DIR");
  ASSERT_NE(build, nullptr);
  df::write_file_atomic(fs::path(build) / "bad_input_table.md", md.str());
  std::cout << md.str();
}

}  // namespace
