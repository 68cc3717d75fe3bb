// The check of an options struct's validate(): one bad field gives a usage error whose message
// names that field. Header-only.
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "base/error.h"
#include "motion/clip.h"

namespace df::test {

// A valid clip standing still in the rest pose: input that passes every check but the options'.
inline motion::MotionClip still_clip(int frames, double fps = 30) {
  motion::MotionClip clip;
  clip.fps = fps;
  clip.frames.resize(frames);
  return clip;
}

// Expects `call` to throw df::Error of kind kUsage with `field` in its message.
template <typename Call>
void expect_usage_error_naming(const std::string& field, Call&& call) {
  try {
    call();
    ADD_FAILURE() << "no error for a bad " << field;
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUsage) << e.what();
    EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << "message does not name " << field << ": "
                                                                     << e.what();
  }
}

}  // namespace df::test
