// The model file loader (src/model/model_file.cpp) and the networks built from what it accepts
// (src/model/runtime.cpp): model_file_from_bytes on arbitrary bytes. The harness rewrites the
// last 4 bytes with the CRC-32 of the rest, so that mutations reach the header, config, tensor-
// list and weight checks behind the checksum (the checksum refusal itself is a unit test). An
// accepted file must: write back to the same bytes' meaning (round trip), and run both stages
// for a few steps through the Generator without any failure other than df::Error.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "base/crc32.h"
#include "base/error.h"
#include "model/generator.h"
#include "model/model_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::uint8_t> bytes(data, data + size);
  if (bytes.size() >= 8) {
    const std::uint32_t crc = df::crc32(bytes.data(), bytes.size() - 4);
    std::memcpy(bytes.data() + bytes.size() - 4, &crc, 4);
  }
  df::model::ModelFile m;
  try {
    m = df::model::model_file_from_bytes(bytes, "fuzz.dfm");
  } catch (const df::Error&) {
    return 0;
  }
  // Round trip: what was accepted writes back to a file that is accepted with the same tensors.
  try {
    const auto again = df::model::model_file_from_bytes(df::model::model_file_to_bytes(m), "roundtrip.dfm");
    if (again.tensors.size() != m.tensors.size()) {
      std::fprintf(stderr, "round trip changed the tensor count\n");
      std::abort();
    }
  } catch (const df::Error& e) {
    std::fprintf(stderr, "our own model file is refused: %s\n", e.what());
    std::abort();
  }
  try {
    const df::model::Generator gen(m, "fuzz.dfm");
    if (gen.config().kind == df::model::ModelKind::kDanceformer) {
      std::vector<df::audio::StepFeatures> beats(5), segs(4);
      for (size_t i = 0; i < beats.size(); ++i) beats[i].fill(0.25f * static_cast<float>(i));
      for (size_t i = 0; i < segs.size(); ++i) segs[i].fill(-0.5f + 0.1f * static_cast<float>(i));
      const auto keys = gen.generate_key_poses(beats, 1);
      if (keys.poses.size() != beats.size()) std::abort();
      if (gen.generate_curve_params(segs, keys.poses, 1).size() != segs.size()) std::abort();
    } else {
      std::vector<df::model::FrameFeatures> frames(6);
      for (size_t i = 0; i < frames.size(); ++i) frames[i].fill(0.1f * static_cast<float>(i));
      if (gen.generate_frames(frames, 1).size() != frames.size()) std::abort();
    }
  } catch (const df::Error&) {
    return 0;
  }
  return 0;
}
