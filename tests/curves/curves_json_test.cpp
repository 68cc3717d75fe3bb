#include "io/curves_json.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <random>

#include "base/error.h"
#include "curve_fixtures.h"
#include "test_util.h"

using namespace df::curves;

TEST(curves_json_test, round_trips_exactly) {
  std::mt19937 rng(8);
  RawCurves raw = df::test::random_curves(rng);
  df::test::TempDir dir;
  // Without a pulse the document has no "pulse"; with one it round-trips.
  df::io::write_curves_json(dir / "plain.json", raw);
  EXPECT_FALSE(nlohmann::json::parse(df::test::read_text(dir / "plain.json")).contains("pulse"));
  EXPECT_EQ(nlohmann::json::parse(df::test::read_text(dir / "plain.json"))["version"], 1);
  EXPECT_EQ(df::io::read_curves_json(dir / "plain.json").pulse.depth, 0.0);
  raw.pulse.beat_times_s = {raw.beat_times_s[0], 0.1 + raw.beat_times_s[0], raw.beat_times_s[1] + 1.0 / 3};
  raw.pulse.depth = 0.2320312;
  df::io::write_curves_json(dir / "c.json", raw);
  const RawCurves back = df::io::read_curves_json(dir / "c.json");
  EXPECT_EQ(back.pulse.depth, raw.pulse.depth);
  EXPECT_EQ(back.pulse.beat_times_s, raw.pulse.beat_times_s);
  ASSERT_EQ(back.num_keys(), raw.num_keys());
  ASSERT_EQ(back.num_segments(), raw.num_segments());
  for (int k = 0; k < raw.num_keys(); ++k) {
    EXPECT_EQ(back.beat_times_s[k], raw.beat_times_s[k]);
    EXPECT_EQ(back.key_poses[k].root_translation_m, raw.key_poses[k].root_translation_m);
    for (int j = 0; j < df::motion::kNumJoints; ++j)
      EXPECT_EQ(back.key_poses[k].local_rotations[j], raw.key_poses[k].local_rotations[j]);
  }
  for (int k = 0; k < raw.num_segments(); ++k) {
    for (int c = 0; c < kNumCurves; ++c) {
      const TcbParams &a = raw.segments[k][c], &b = back.segments[k][c];
      EXPECT_EQ(a.tension, b.tension);
      EXPECT_EQ(a.continuity, b.continuity);
      EXPECT_EQ(a.bias, b.bias);
      EXPECT_EQ(a.u1, b.u1);
      EXPECT_EQ(a.d1, b.d1);
      EXPECT_EQ(a.u2, b.u2);
      EXPECT_EQ(a.d2, b.d2);
    }
  }
  // The document names its format, version, curves and parameter order.
  const auto j = nlohmann::json::parse(df::test::read_text(dir / "c.json"));
  EXPECT_EQ(j["format"], "danceformer.curves");
  EXPECT_EQ(j["version"], 2);  // with a pulse
  EXPECT_EQ(j["curves"].size(), 99u);
  EXPECT_EQ(j["curves"][3], "Pelvis.rotation.x");
  EXPECT_EQ(j["parameters"][4], "d1");
  EXPECT_EQ(j["skeleton"].size(), 24u);
}

TEST(curves_json_test, bad_documents_get_errors_naming_the_problem) {
  std::mt19937 rng(9);
  df::test::RandomCurveSpec spec;
  spec.num_beats = 3;
  const std::string good = df::io::curves_to_json(df::test::random_curves(rng, spec));
  ASSERT_NO_THROW(df::io::curves_from_json(good, "good.json"));
  auto error_of = [](const std::string& text) -> std::string {
    try {
      df::io::curves_from_json(text, "bad.json");
    } catch (const df::Error& e) {
      EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
      return e.what();
    }
    return "no error";
  };
  auto edited = [&](const std::function<void(nlohmann::json&)>& f) {
    auto j = nlohmann::json::parse(good);
    f(j);
    return j.dump();
  };
  EXPECT_NE(error_of("{not json").find("bad.json: not valid JSON"), std::string::npos);
  EXPECT_NE(error_of(edited([](auto& j) { j["format"] = "danceformer.motion"; })).find("format"),
            std::string::npos);
  EXPECT_NE(error_of(edited([](auto& j) { j["version"] = 3; })).find("unsupported \"version\" 3 (this build reads 1 to 2)"),
            std::string::npos);
  EXPECT_NE(error_of(edited([](auto& j) { j["version"] = 0; })).find("unsupported \"version\" 0"), std::string::npos);
  EXPECT_NE(error_of(edited([](auto& j) { j.erase("segments"); })).find("no \"segments\""),
            std::string::npos);
  EXPECT_NE(error_of(edited([](auto& j) { j["segments"][0].erase(5); }))
                .find("segments[0] has 98 elements, expected 99"),
            std::string::npos);
  EXPECT_NE(error_of(edited([](auto& j) { j["segments"][1][7][2] = "x"; }))
                .find("segments[1][7] (bias) is not a number"),
            std::string::npos);
  EXPECT_NE(error_of(edited([](auto& j) { j["key_poses"][0]["rotations_xyzw"][3] = {0, 0, 1}; }))
                .find("key_poses[0].rotations_xyzw[3] has 3 elements"),
            std::string::npos);
  // Parsed but invalid curves: validate()'s message.
  EXPECT_NE(error_of(edited([](auto& j) { j["segments"][0][0][0] = 3.0; }))
                .find("bad.json: invalid curves: segment 0 root_translation.x: tension 3"),
            std::string::npos);
  EXPECT_NE(error_of(edited([](auto& j) { j["beat_times_s"][1] = 0.0; })).find("not strictly increasing"),
            std::string::npos);
  EXPECT_NE(error_of(edited([](auto& j) { j["pulse"] = {{"depth", 0.3}}; })).find("pulse has no \"beat_times_s\""),
            std::string::npos);
  EXPECT_NE(error_of(edited([](auto& j) { j["pulse"] = {{"depth", "deep"}, {"beat_times_s", {0, 1}}}; }))
                .find("pulse.depth is not a number"),
            std::string::npos);
  EXPECT_NE(error_of(edited([](auto& j) { j["pulse"] = {{"depth", 1.5}, {"beat_times_s", {0, 1}}}; }))
                .find("bad.json: invalid curves: pulse depth 1.5 is outside [0, 0.9]"),
            std::string::npos);
  // Missing file.
  EXPECT_THROW(df::io::read_curves_json("/nonexistent/c.json"), df::Error);
}

TEST(curves_json_test, writing_invalid_curves_is_refused_and_leaves_no_file) {
  std::mt19937 rng(10);
  RawCurves raw = df::test::random_curves(rng);
  raw.segments[0][0].u1 = 0.9;
  df::test::TempDir dir;
  EXPECT_THROW(df::io::write_curves_json(dir / "c.json", raw), df::Error);
  EXPECT_TRUE(dir.files().empty());
}
