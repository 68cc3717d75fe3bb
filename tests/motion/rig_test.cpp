// The rig name table (motion/skeleton.h): 24 distinct names per rig, the SMPL column
// = Skeleton::names, every name back to its joint, rig_from_string's errors.
#include <gtest/gtest.h>

#include <set>
#include <string>

#include "base/error.h"
#include "motion/skeleton.h"

using df::motion::Rig;

TEST(RigTest, EveryRigHas24DistinctNamesThatMapBack) {
  for (Rig rig : df::motion::kRigs) {
    std::set<std::string> names, lowered;
    for (int j = 0; j < df::motion::kNumJoints; ++j) {
      const std::string n(df::motion::joint_name(j, rig));
      EXPECT_FALSE(n.empty());
      names.insert(n);
      std::string l = n;
      for (auto& c : l) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      lowered.insert(l);
      EXPECT_EQ(df::motion::find_rig_joint(n, rig), j) << n;
      EXPECT_EQ(df::motion::find_rig_joint(l, rig), j) << l << ": case-insensitive";
    }
    EXPECT_EQ(names.size(), 24u) << df::motion::rig_name(rig);
    EXPECT_EQ(lowered.size(), 24u) << df::motion::rig_name(rig) << ": distinct ignoring case";
    EXPECT_EQ(df::motion::rig_from_string(df::motion::rig_name(rig)), rig);
  }
}

TEST(RigTest, SmplColumnIsTodaysNames) {
  const auto& sk = df::motion::smpl_skeleton();
  for (int j = 0; j < df::motion::kNumJoints; ++j) EXPECT_EQ(df::motion::joint_name(j, Rig::kSmpl), sk.names[j]);
}

TEST(RigTest, KnownNames) {
  EXPECT_EQ(df::motion::joint_name(0, Rig::kMixamo), "mixamorig:Hips");
  EXPECT_EQ(df::motion::joint_name(1, Rig::kMixamo), "mixamorig:LeftUpLeg");
  EXPECT_EQ(df::motion::joint_name(3, Rig::kMixamo), "mixamorig:Spine");
  EXPECT_EQ(df::motion::joint_name(13, Rig::kMixamo), "mixamorig:LeftShoulder");  // the collar
  EXPECT_EQ(df::motion::joint_name(0, Rig::kUnreal), "pelvis");
  EXPECT_EQ(df::motion::joint_name(3, Rig::kUnreal), "spine_01");
  EXPECT_EQ(df::motion::joint_name(1, Rig::kUnreal), "thigh_l");
  EXPECT_EQ(df::motion::joint_name(0, Rig::kUnity), "Hips");
  EXPECT_EQ(df::motion::joint_name(1, Rig::kUnity), "LeftUpperLeg");
  EXPECT_EQ(df::motion::joint_name(9, Rig::kUnity), "UpperChest");
  // Mixamo's namespace is optional and may be numbered.
  EXPECT_EQ(df::motion::find_rig_joint("mixamorig1:Spine1", Rig::kMixamo), 6);
  EXPECT_EQ(df::motion::find_rig_joint("LeftToeBase", Rig::kMixamo), 10);
  EXPECT_EQ(df::motion::find_rig_joint("mixamorigLeftHand", Rig::kMixamo), 20);  // three.js
  EXPECT_EQ(df::motion::find_rig_joint("L_Hip", Rig::kMixamo), std::nullopt);
}

TEST(RigTest, DetectsTheRigOfMostNames) {
  std::vector<std::string> mixamo, unity;
  for (int j = 0; j < df::motion::kNumJoints; ++j) {
    mixamo.emplace_back(df::motion::joint_name(j, Rig::kMixamo));
    unity.emplace_back(df::motion::joint_name(j, Rig::kUnity));
  }
  EXPECT_EQ(df::motion::detect_rig(mixamo, 10), Rig::kMixamo);
  EXPECT_EQ(df::motion::detect_rig(unity, 10), Rig::kUnity);
  EXPECT_EQ(df::motion::detect_rig(unity, 24), std::nullopt) << "the reader's own names know them all";
}

TEST(RigTest, UnknownRigIsAUsageErrorNamingTheChoices) {
  try {
    df::motion::rig_from_string("bogus");
    FAIL() << "no error";
  } catch (const df::Error& e) {
    EXPECT_EQ(e.kind(), df::ErrorKind::kUsage);
    const std::string w = e.what();
    EXPECT_NE(w.find("bogus"), std::string::npos) << w;
    EXPECT_NE(w.find("smpl, mixamo, unreal, unity"), std::string::npos) << w;
  }
  EXPECT_EQ(df::motion::rig_from_string("Mixamo"), Rig::kMixamo);
}
