// Dance with Melody: reader validation, retargeting on synthetic FK fixtures (the solver must
// recover known rotations) and on a real sequence.
#include "data/dwm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "base/error.h"
#include "motion/clip.h"
#include "test_util.h"

using namespace df;
using namespace df::motion;
using df::data::DwmFrame;
namespace dw = df::data::dwm;

namespace {

enum : int {
  kPelvis = 0, kLHip, kRHip, kSpine1, kLKnee, kRKnee, kSpine2, kLAnkle, kRAnkle, kSpine3,
  kLFoot, kRFoot, kNeck, kLCollar, kRCollar, kHead, kLShoulder, kRShoulder, kLElbow, kRElbow,
  kLWrist, kRWrist
};

// A pose whose limbs bend the natural way (knees about +x, elbows forward), with twists, a
// turned and tilted pelvis, a bent spine (spine1 only) and a turned neck.
Pose known_pose(double phase) {
  Pose p;
  p.root_translation_m = {0.3 + 0.1 * phase, 0.95, -0.2};
  auto aa = [](double x, double y, double z) { return from_axis_angle(Vec3{x, y, z}); };
  p.local_rotations[kPelvis] = aa(0.05, 0.7 + phase, -0.04);
  p.local_rotations[kSpine1] = aa(0.15, 0.2 * phase, 0.05);
  p.local_rotations[kNeck] = aa(0.1, 0.3, 0.0);
  p.local_rotations[kLHip] = aa(-0.5, 0.2, 0.1);
  p.local_rotations[kRHip] = aa(-0.2 - 0.2 * phase, -0.3, -0.1);
  p.local_rotations[kLKnee] = aa(0.8, 0, 0);
  p.local_rotations[kRKnee] = aa(0.5 + 0.3 * phase, 0, 0);
  p.local_rotations[kLAnkle] = aa(0.1, 0.1, 0);
  p.local_rotations[kRAnkle] = aa(-0.1, 0.0, 0.05);
  p.local_rotations[kLShoulder] = aa(0.3, 0.4, -0.6);
  p.local_rotations[kRShoulder] = aa(-0.2, -0.5, 0.7);
  p.local_rotations[kLElbow] = aa(0, -1.0, 0);  // forearm flexes forward
  p.local_rotations[kRElbow] = aa(0, 0.9 + 0.2 * phase, 0);
  return p;
}

// The 23 Dance with Melody points a pose would give, in cm: joints where the data has them,
// the lower-spine point at spine1, head points 7 cm either side of the head joint, heels
// behind and below the ankles.
DwmFrame dwm_frame_of(const Pose& pose) {
  const WorldPose w = forward_kinematics(smpl_skeleton(), pose);
  const auto& P = w.positions_m;
  auto in_frame = [&](int joint, const Vec3& offset) { return P[joint] + rotate(w.rotations[joint], offset); };
  DwmFrame f{};
  f[dw::kHeadRight] = in_frame(kHead, {-0.07, 0, 0});
  f[dw::kHeadLeft] = in_frame(kHead, {0.07, 0, 0});
  f[dw::kLowerSpine] = P[kSpine1];
  f[dw::kRShoulder] = P[kRShoulder], f[dw::kRElbow] = P[kRElbow], f[dw::kRWrist] = P[kRWrist];
  f[dw::kRForearm] = (P[kRElbow] + P[kRWrist]) * 0.5;
  f[dw::kLShoulder] = P[kLShoulder], f[dw::kLElbow] = P[kLElbow], f[dw::kLWrist] = P[kLWrist];
  f[dw::kLForearm] = (P[kLElbow] + P[kLWrist]) * 0.5;
  f[dw::kRHip] = P[kRHip], f[dw::kRKnee] = P[kRKnee], f[dw::kRAnkle] = P[kRAnkle];
  f[dw::kLHip] = P[kLHip], f[dw::kLKnee] = P[kLKnee], f[dw::kLAnkle] = P[kLAnkle];
  f[dw::kRHeel] = in_frame(kRAnkle, {0, -0.05, -0.05});
  f[dw::kLHeel] = in_frame(kLAnkle, {0, -0.05, -0.05});
  f[dw::kRToe] = P[kRFoot], f[dw::kLToe] = P[kLFoot];
  f[dw::kLForearmMarker] = f[dw::kLForearm];
  f[dw::kRHandMarker] = P[kRWrist];
  for (auto& v : f) v = v * 100.0;
  return f;
}

data::DwmSequence synthetic_sequence(int frames) {
  data::DwmSequence seq;
  seq.name = "synthetic";
  for (int t = 0; t < frames; ++t) seq.positions_cm.push_back(dwm_frame_of(known_pose(t / double(frames))));
  return seq;
}

void write_pair(const std::filesystem::path& dir, const std::string& skeletons,
                const std::string& config = R"({"start_position": 10, "end_position": 20})",
                bool audio = true) {
  std::filesystem::create_directories(dir);
  test::write_text(dir / "skeletons.json", skeletons);
  test::write_text(dir / "config.json", config);
  if (audio) test::write_text(dir / "audio.mp3", "not decoded by the reader");
}

std::string skeletons_json(int frames, int points = 23, const std::string& value = "1.5") {
  std::string s = "{\"length\": " + std::to_string(frames) + ", \"center\": [";
  for (int t = 0; t < frames; ++t) s += std::string(t ? "," : "") + "[100, 90, 40]";
  s += "], \"skeletons\": [";
  for (int t = 0; t < frames; ++t) {
    s += t ? ",[" : "[";
    for (int j = 0; j < points; ++j) s += std::string(j ? "," : "") + "[" + value + ", 2, 3]";
    s += "]";
  }
  return s + "]}";
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInput) << e.what();
    return e.what();
  }
  ADD_FAILURE() << "no error thrown";
  return "";
}

}  // namespace

TEST(dwm_test, reader_reads_world_positions_and_config) {
  test::TempDir tmp;
  write_pair(tmp / "DANCE_X_1", skeletons_json(3));
  const auto seq = data::read_dwm_sequence(tmp / "DANCE_X_1");
  EXPECT_EQ(seq.name, "DANCE_X_1");
  ASSERT_EQ(seq.positions_cm.size(), 3u);
  EXPECT_TRUE(test::near(seq.positions_cm[2][5], Vec3{101.5, 92, 43}, 1e-12));  // skeleton + center
  EXPECT_EQ(seq.start_position, 10);
  EXPECT_EQ(seq.end_position, 20);
  EXPECT_DOUBLE_EQ(seq.nominal_start_s(), 0.4);
  EXPECT_EQ(seq.audio_path, tmp / "DANCE_X_1" / "audio.mp3");
}

TEST(dwm_test, reader_rejects_bad_input_naming_the_file) {
  test::TempDir tmp;
  write_pair(tmp / "no_audio", skeletons_json(3), R"({"start_position": 0, "end_position": 5})", false);
  EXPECT_NE(error_of([&] { data::read_dwm_sequence(tmp / "no_audio"); }).find("audio.mp3: missing file"),
            std::string::npos);
  std::filesystem::create_directories(tmp / "empty");
  EXPECT_NE(error_of([&] { data::read_dwm_sequence(tmp / "empty"); }).find("skeletons.json: missing file"),
            std::string::npos);
  write_pair(tmp / "shape", skeletons_json(3, 22));
  const std::string shape = error_of([&] { data::read_dwm_sequence(tmp / "shape"); });
  EXPECT_NE(shape.find("skeletons.json"), std::string::npos);
  EXPECT_NE(shape.find("expected 23 points"), std::string::npos);
  write_pair(tmp / "nan", skeletons_json(3, 23, "NaN"));
  EXPECT_NE(error_of([&] { data::read_dwm_sequence(tmp / "nan"); }).find("skeletons.json: not valid JSON"),
            std::string::npos);
  write_pair(tmp / "null", skeletons_json(3, 23, "null"));
  EXPECT_NE(error_of([&] { data::read_dwm_sequence(tmp / "null"); }).find("not a number"), std::string::npos);
  write_pair(tmp / "length", "{\"length\": 5" + skeletons_json(3).substr(12));
  EXPECT_NE(error_of([&] { data::read_dwm_sequence(tmp / "length"); }).find("\"length\" is 5"),
            std::string::npos);
  write_pair(tmp / "config", skeletons_json(3), R"({"start_position": 9, "end_position": 2})");
  EXPECT_NE(error_of([&] { data::read_dwm_sequence(tmp / "config"); }).find("config.json"),
            std::string::npos);
  write_pair(tmp / "one", skeletons_json(1));
  EXPECT_NE(error_of([&] { data::read_dwm_sequence(tmp / "one"); }).find("fewer than 2 frames"),
            std::string::npos);
}

TEST(dwm_test, retargeting_recovers_known_rotations_from_fk_positions) {
  const auto seq = synthetic_sequence(12);
  data::RetargetOptions exact;
  exact.floor_to_zero = false;
  exact.aim_at_positions = false;  // every bone along its observed direction: exact recovery
  const auto r = data::retarget_dwm(seq, exact);
  ASSERT_EQ(r.clip.num_frames(), 12);
  EXPECT_EQ(r.clip.validation_error(), "");
  const Skeleton& sk = smpl_skeleton();
  for (int t = 0; t < 12; ++t) {
    const Pose truth = known_pose(t / 12.0);
    const Pose& got = r.clip.frames[t];
    const WorldPose wt = forward_kinematics(sk, truth), wg = forward_kinematics(sk, got);
    // The joints the data drives: exact rotations.
    for (int j : {kPelvis, kLHip, kRHip, kLKnee, kRKnee, kLShoulder, kRShoulder, kLElbow, kRElbow}) {
      EXPECT_TRUE(test::same_rotation(wg.rotations[j], wt.rotations[j], 1e-6)) << "frame " << t << " " << sk.names[j];
    }
    // The chest (spine3) world rotation: exact; the spine's split among spine1-3 is a choice.
    EXPECT_TRUE(test::same_rotation(wg.rotations[kSpine3], wt.rotations[kSpine3], 1e-6)) << t;
    EXPECT_TRUE(test::near(got.root_translation_m, truth.root_translation_m, 1e-9));
    // Every joint position except those beyond the spine split (sub-mm) and the ankle roll.
    for (int j = 0; j < kNumJoints; ++j) {
      EXPECT_LT(norm(wg.positions_m[j] - wt.positions_m[j]), 0.004) << "frame " << t << " " << sk.names[j];
    }
    for (int j : {kLFoot, kRFoot, kLAnkle, kRAnkle, kLWrist, kRWrist, kLKnee, kRKnee}) {
      EXPECT_LT(norm(wg.positions_m[j] - wt.positions_m[j]), 1e-6) << "frame " << t << " " << sk.names[j];
    }
  }
  const auto q = data::evaluate_retarget(seq, r);
  EXPECT_LT(q.mean_bone_angle_deg, 0.2);
  EXPECT_LT(q.mean_position_error_frame_scaled_mm, 3.0);

  // The default (aiming on the dancer-scaled skeleton): the same pose up to the small
  // differences of that skeleton's fitted spine and widths.
  const auto ra = data::retarget_dwm(seq, {false, true});
  for (int t = 0; t < 12; ++t) {
    const WorldPose wt = forward_kinematics(sk, known_pose(t / 12.0)), wg = forward_kinematics(sk, ra.clip.frames[t]);
    for (int j = 0; j < kNumJoints; ++j) {
      EXPECT_LT(norm(wg.positions_m[j] - wt.positions_m[j]), 0.01) << "frame " << t << " " << sk.names[j];
      // (The ankle's roll comes from the heel marker, whose rest offset is a convention of the
      // fixture, so ankles and feet are checked by position only.)
      if (j == kLAnkle || j == kRAnkle || j == kLFoot || j == kRFoot) continue;
      if (j == kSpine1 || j == kSpine2) continue;  // the split of the spine bend is a choice
      EXPECT_LT(angle_between(wg.rotations[j], wt.rotations[j]), 3.0 * M_PI / 180) << "frame " << t << " " << sk.names[j];
    }
  }
}

TEST(dwm_test, retargeting_settles_left_and_right) {
  // Side B (12-20) is the dancer's left: the SMPL L_ joints must land on it.
  const auto seq = synthetic_sequence(2);
  const auto r = data::retarget_dwm(seq, {false});
  const WorldPose w = forward_kinematics(smpl_skeleton(), r.clip.frames[0]);
  EXPECT_TRUE(test::near(w.positions_m[kLKnee], seq.positions_cm[0][dw::kLKnee] * 0.01, 1e-6));
  EXPECT_TRUE(test::near(w.positions_m[kRKnee], seq.positions_cm[0][dw::kRKnee] * 0.01, 1e-6));
  // A mirrored input (x negated: left and right swap roles) must not be recovered as the same pose.
  auto mirrored = seq;
  for (auto& f : mirrored.positions_cm) for (auto& p : f) p.x = -p.x;
  const auto rm = data::retarget_dwm(mirrored, {false});
  EXPECT_FALSE(test::same_rotation(rm.clip.frames[0].local_rotations[kLKnee],
                                   r.clip.frames[0].local_rotations[kLKnee], 1e-3) &&
               test::same_rotation(rm.clip.frames[0].local_rotations[kLHip],
                                   r.clip.frames[0].local_rotations[kLHip], 1e-3));
}

TEST(dwm_test, per_frame_floor_follows_a_drifting_floor) {
  // A dancer holding one pose on a floor that rises by 30 cm over 40 s (the real pairs drift up
  // to 49 cm over minutes): after retargeting every frame's lowest foot point is on y = 0 (a
  // constant shift would leave +-15 cm).
  data::DwmSequence seq;
  const DwmFrame still = dwm_frame_of(known_pose(0.5));
  for (int t = 0; t < 1000; ++t) {
    DwmFrame f = still;
    for (auto& p : f) p.y += 30.0 * t / 999.0;
    seq.positions_cm.push_back(f);
  }
  const auto r = data::retarget_dwm(seq);  // floor_to_zero by default
  const auto r0 = data::retarget_dwm(seq, {false});
  ASSERT_EQ(r.floor_shift_per_frame_m.size(), r.clip.frames.size());
  double worst = 0;
  const auto pos = joint_positions(smpl_skeleton(), r.clip);
  for (size_t t = 50; t + 50 < pos.size(); ++t) {  // away from the ends, where the window is clamped
    const auto& p = pos[t];
    worst = std::max(worst, std::abs(std::min({p[kLAnkle].y, p[kRAnkle].y, p[kLFoot].y, p[kRFoot].y})));
  }
  EXPECT_LT(worst, 0.015);
  EXPECT_NEAR(r.floor_drift_m, 0.30, 0.03);
  EXPECT_LT(r.residual_floor_drift_m, 0.02);
  for (size_t t : {0u, 500u, 999u})
    EXPECT_NEAR(r.clip.frames[t].root_translation_m.y - r0.clip.frames[t].root_translation_m.y,
                r.floor_shift_per_frame_m[t], 1e-12);
}

TEST(dwm_test, real_sequence_meets_the_retargeting_targets) {
  DF_REQUIRE_SHARED_DATA("dance_with_melody/DANCE_W_23");
  const auto seq = data::read_dwm_sequence(test::shared_data_dir() / "dance_with_melody" / "DANCE_W_23");
  EXPECT_EQ(seq.positions_cm.size(), 1023u);  // index.csv
  EXPECT_EQ(seq.end_position, 1036);
  const auto r = data::retarget_dwm(seq);
  EXPECT_EQ(r.clip.validation_error(), "");
  const auto q = data::evaluate_retarget(seq, r);
  EXPECT_LT(q.mean_bone_angle_deg, 5.0);
  EXPECT_LT(q.mean_position_error_mm, 30.0);
  EXPECT_LT(q.mean_position_error_frame_scaled_mm, 30.0);
  // The data's floor is near y = 5 cm; the shift moves the SMPL toes onto y = 0.
  EXPECT_LT(std::abs(r.floor_shift_m), 0.3);
  // The dancer faces where the feet point: the pelvis's forward (+z) agrees with toe - heel.
  int agree = 0;
  for (size_t t = 0; t < seq.positions_cm.size(); ++t) {
    const Vec3 fwd = rotate(r.clip.frames[t].local_rotations[0], Vec3{0, 0, 1});
    const auto& f = seq.positions_cm[t];
    const Vec3 feet = (f[dw::kLToe] - f[dw::kLHeel]) + (f[dw::kRToe] - f[dw::kRHeel]);
    agree += dot(Vec3{fwd.x, 0, fwd.z}, Vec3{feet.x, 0, feet.z}) > 0;
  }
  EXPECT_GT(agree, 0.95 * seq.positions_cm.size());
}

TEST(dwm_test, read_dwm_motion_is_read_plus_retarget) {
  DF_REQUIRE_SHARED_DATA("dance_with_melody/DANCE_W_24");
  const auto dir = test::shared_data_dir() / "dance_with_melody" / "DANCE_W_24";
  const MotionClip clip = data::read_dwm_motion(dir);
  EXPECT_DOUBLE_EQ(clip.fps, 25.0);
  EXPECT_EQ(clip.num_frames(), 970);
  const auto again = data::retarget_dwm(data::read_dwm_sequence(dir)).clip;
  EXPECT_EQ(clip.frames[500].local_rotations, again.frames[500].local_rotations);
}
