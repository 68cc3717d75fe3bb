// The AIST++ and PhantomDance readers on fixtures written to their documented formats by
// committed scripts (Debian's /usr/bin/python3 + numpy), with expected positions worked out
// independently (the scripts' own FK) and by hand.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "base/file.h"
#include "io/formats.h"
#include "io/motion_io.h"
#include "io_test_helpers.h"

using namespace df;
using namespace df::motion;
using df::test::TempDir;

namespace {

constexpr const char* kPython = "/usr/bin/python3";

bool have_numpy() {
  static const bool ok = std::filesystem::exists(kPython) &&
                         test::run_program({kPython, "-c", "import numpy"}).exit_code == 0;
  return ok;
}

#define REQUIRE_NUMPY()                                                                 \
  do {                                                                                  \
    if (!have_numpy()) GTEST_SKIP() << "needs /usr/bin/python3 with numpy (python3-numpy)"; \
  } while (0)

void make_fixture(const std::string& script, const std::vector<std::string>& args) {
  std::vector<std::string> argv = {kPython, (test::source_dir() / "tests/fixtures" / script).string()};
  argv.insert(argv.end(), args.begin(), args.end());
  const auto r = test::run_program(argv);
  ASSERT_EQ(r.exit_code, 0) << r.err;
}

// Max distance between our FK of `clip` and the expected positions of expected.json.
double max_error_vs_expected(const MotionClip& clip, const std::filesystem::path& expected_json) {
  const auto doc = nlohmann::json::parse(read_file_text(expected_json));
  const auto& exp = doc["positions_m"];
  EXPECT_EQ(exp.size(), clip.frames.size());
  double worst = 0;
  const auto pos = joint_positions(smpl_skeleton(), clip);
  for (size_t t = 0; t < std::min(exp.size(), pos.size()); ++t) {
    for (int j = 0; j < kNumJoints; ++j) {
      const Vec3 e{exp[t][j][0], exp[t][j][1], exp[t][j][2]};
      worst = std::max(worst, norm(pos[t][j] - e));
    }
  }
  return worst;
}

std::string aist_error(const std::string& bytes) {
  try {
    io::parse_aist(std::span(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()), "bad.pkl");
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kInput);
    return e.what();
  }
  return "(no error)";
}

}  // namespace

class AistProtocols : public ::testing::TestWithParam<std::tuple<int, std::string>> {};

TEST_P(AistProtocols, matches_the_scripts_own_forward_kinematics) {
  REQUIRE_NUMPY();
  TempDir dir;
  const auto [protocol, dtype] = GetParam();
  make_fixture("make_aist_fixture.py", {dir.path().string(), std::to_string(protocol), dtype});
  const auto clip = io::read_motion(dir / "motion.pkl");
  EXPECT_DOUBLE_EQ(clip.fps, 60.0);
  ASSERT_EQ(clip.num_frames(), 5);
  EXPECT_LT(max_error_vs_expected(clip, dir / "expected.json"), 1e-6);

  // By hand: frame 0 is the rest pose with the pelvis at (0, 0.9, 0) m (trans / scaling);
  // frame 1 turns the body 90 deg about y, (x, y, z) -> (z, y, -x), pelvis at (0.5, 0.9, -0.25).
  const auto& o = smpl_skeleton().rest_offsets_m;
  const double tol = dtype == "float32" ? 1e-6 : 1e-9;
  auto w = forward_kinematics(smpl_skeleton(), clip.frames[0]);
  EXPECT_TRUE(test::near(w.positions_m[0], Vec3{0, 0.9, 0}, tol));
  EXPECT_TRUE(test::near(w.positions_m[4], Vec3{0, 0.9, 0} + o[1] + o[4], tol));
  w = forward_kinematics(smpl_skeleton(), clip.frames[1]);
  const Vec3 hip = o[1];
  EXPECT_TRUE(test::near(w.positions_m[1], Vec3{0.5 + hip.z, 0.9 + hip.y, -0.25 - hip.x}, tol));
}

INSTANTIATE_TEST_SUITE_P(pickle, AistProtocols,
                         ::testing::Values(std::tuple{2, "float64"}, std::tuple{3, "float64"},
                                           std::tuple{4, "float64"}, std::tuple{4, "float32"},
                                           std::tuple{5, "float32"}));

TEST(aist_test, refuses_code_wrong_shapes_and_truncation) {
  REQUIRE_NUMPY();
  TempDir dir;
  make_fixture("make_aist_fixture.py", {dir.path().string(), "4"});
  const auto good = read_file_bytes(dir / "motion.pkl");
  const std::string g(good.begin(), good.end());
  // Truncated at several points.
  for (size_t cut : {size_t{1}, size_t{40}, g.size() / 2, g.size() - 1}) {
    const auto e = aist_error(g.substr(0, cut));
    EXPECT_NE(e.find("bad.pkl"), std::string::npos) << e;
    EXPECT_TRUE(e.find("truncated") != std::string::npos || e.find("malformed") != std::string::npos ||
                e.find("not a Python pickle") != std::string::npos) << cut << ": " << e;
  }
  // A pickle that would run os.system: refused before anything runs.
  const std::string evil = std::string("\x80\x02") + "cos\nsystem\nq\x00X\x04\x00\x00\x00echo\x85R.";
  EXPECT_NE(aist_error(evil).find("refusing Python object os.system"), std::string::npos) << aist_error(evil);
  EXPECT_NE(aist_error("").find("empty"), std::string::npos);
  EXPECT_NE(aist_error("not a pickle").find("not a Python pickle"), std::string::npos);
  // Wrong shapes, a missing key, non-finite values: written by numpy.
  const std::string script = R"(
import pickle, sys, numpy as np
d = sys.argv[1]
def dump(name, obj):
    with open(d + "/" + name, "wb") as f: pickle.dump(obj, f, protocol=4)
ok = dict(smpl_poses=np.zeros((3, 72)), smpl_trans=np.zeros((3, 3)), smpl_scaling=np.array([1.0]))
dump("shape.pkl", dict(ok, smpl_poses=np.zeros((3, 69))))
dump("rows.pkl", dict(ok, smpl_trans=np.zeros((2, 3))))
dump("nokey.pkl", {k: v for k, v in ok.items() if k != "smpl_trans"})
nan = np.zeros((3, 72)); nan[1, 5] = np.nan
dump("nan.pkl", dict(ok, smpl_poses=nan))
dump("scale.pkl", dict(ok, smpl_scaling=np.array([0.0])))
dump("list.pkl", [1, 2, 3])
)";
  const auto r = test::run_program({kPython, "-c", script, dir.path().string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto err = [&](const char* name) {
    try {
      io::read_motion(dir / name);
    } catch (const df::Error& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_NE(err("shape.pkl").find("(N, 72)"), std::string::npos) << err("shape.pkl");
  EXPECT_NE(err("rows.pkl").find("smpl_trans"), std::string::npos);
  EXPECT_NE(err("nokey.pkl").find("missing \"smpl_trans\""), std::string::npos);
  EXPECT_NE(err("nan.pkl").find("not finite"), std::string::npos);
  EXPECT_NE(err("scale.pkl").find("positive"), std::string::npos);
  EXPECT_NE(err("list.pkl").find("not a dict"), std::string::npos);
}

TEST(phantomdance_test, matches_positions_worked_out_on_the_unity_side) {
  REQUIRE_NUMPY();
  TempDir dir;
  make_fixture("make_phantomdance_fixture.py", {dir.path().string()});
  const auto clip = io::read_motion(dir / "motion.json");  // told apart from ours by its fields
  EXPECT_DOUBLE_EQ(clip.fps, 30.0);
  ASSERT_EQ(clip.num_frames(), 4);
  EXPECT_LT(max_error_vs_expected(clip, dir / "expected.json"), 1e-6);
  const auto again = io::read_motion(dir / "motion.json", io::MotionFormat::kPhantomDance);
  EXPECT_LT(test::max_position_error_m(clip, again), 1e-12);
}

TEST(phantomdance_test, hand_worked_turn_and_mirror) {
  // Every bone's Unity world rotation is +90 deg about Unity's y: (x, y, z) -> (z, y, -x) in
  // Unity's frame; the root is at Unity (1, 2, 3). On the Unity side L_Hip's offset is SMPL's
  // with x negated, o' = (-ox, oy, oz) -> rotated (oz, oy, ox) -> world (1 + oz, 2 + oy, 3 + ox),
  // mirrored back to ours: (-1 - oz, 2 + oy, 3 + ox).
  nlohmann::json doc;
  const auto& sk = smpl_skeleton();
  for (int j = 0; j < kNumJoints; ++j) doc["bone_name"].push_back(std::string(sk.names[j]));
  doc["root_positions"] = {{1, 2, 3}};
  const double s = std::sqrt(0.5);
  nlohmann::json frame = nlohmann::json::array();
  for (int j = 0; j < kNumJoints; ++j) frame.push_back({0, s, 0, s});
  doc["rotations"] = {frame};
  const auto clip = io::parse_phantomdance(doc.dump(), "hand.json");
  const auto w = forward_kinematics(sk, clip.frames[0]);
  const Vec3 o = sk.rest_offsets_m[1];
  EXPECT_TRUE(test::near(w.positions_m[0], Vec3{-1, 2, 3}, 1e-12));
  EXPECT_TRUE(test::near(w.positions_m[1], Vec3{-1 - o.z, 2 + o.y, 3 + o.x}, 1e-12));
  // All bones share the world rotation, so every local rotation below the root is identity.
  EXPECT_TRUE(test::same_rotation(clip.frames[0].local_rotations[4], Quat::identity(), 1e-12));
}

TEST(phantomdance_test, errors) {
  const auto& sk = smpl_skeleton();
  nlohmann::json doc;
  for (int j = 0; j < kNumJoints; ++j) doc["bone_name"].push_back(std::string(sk.names[j]));
  doc["root_positions"] = {{0, 1, 0}};
  nlohmann::json frame = nlohmann::json::array();
  for (int j = 0; j < kNumJoints; ++j) frame.push_back({0, 0, 0, 1});
  doc["rotations"] = {frame};
  auto err = [](const nlohmann::json& d) {
    try {
      io::parse_phantomdance(d.dump(), "pd.json");
    } catch (const df::Error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_EQ(err(doc), "(no error)");
  auto d = doc;
  d["bone_name"][3] = "Tail";
  EXPECT_NE(err(d).find("unknown joint name \"Tail\""), std::string::npos) << err(d);
  d = doc;
  d["rotations"][0][2] = {0, 0, 1};
  EXPECT_NE(err(d).find("must have 4 elements"), std::string::npos) << err(d);
  d = doc;
  d["rotations"][0][2] = {0, 0, 0, 3};
  EXPECT_NE(err(d).find("not a unit quaternion"), std::string::npos) << err(d);
  d = doc;
  d["root_positions"].push_back({0, 1, 0});
  EXPECT_NE(err(d).find("one entry per frame"), std::string::npos) << err(d);
}

TEST(phantomdance_test, official_smpl_bone_map_has_identity_initial_rotations) {
  // The reader drops the toolkit's initial-rotation step because the official SMPL rig's
  // initial world rotations are all identity; check that against the toolkit's bone map.
  DF_REQUIRE_SHARED_DATA("phantomdance_format/Official_SMPL_bone_map.json");
  const auto map = nlohmann::json::parse(
      read_file_text(test::shared_data_dir() / "phantomdance_format/Official_SMPL_bone_map.json"));
  ASSERT_EQ(map.size(), 24u);
  std::array<bool, kNumJoints> seen{};
  for (const auto& bone : map) {
    const auto j = smpl_skeleton().find(bone["boneName"].get<std::string>());
    ASSERT_TRUE(j.has_value()) << bone["boneName"];
    seen[*j] = true;
    const auto& r = bone["initialRotation"];
    EXPECT_TRUE(test::same_rotation(Quat{r["x"], r["y"], r["z"], r["w"]}, Quat::identity(), 1e-12))
        << bone["boneName"];
    // Its parent in the bone path is its SMPL parent.
    const std::string path = bone["bonePath"];
    const int p = smpl_skeleton().parents[*j];
    if (p >= 0) {
      const std::string parent_part = path.substr(0, path.rfind('/'));
      const std::string parent_name = parent_part.substr(parent_part.rfind('/') + 1);
      EXPECT_EQ(smpl_skeleton().find(parent_name), p) << path;
    }
  }
  for (int j = 0; j < kNumJoints; ++j) EXPECT_TRUE(seen[j]) << smpl_skeleton().names[j];
}
