// The prepared dataset cache (src/data/dataset.h): load_dataset on a temporary file. The file's
// checksum would stop almost every mutation at "corrupt", so by default the input is taken as
// the payload and wrapped in a valid envelope (magic, version, size, FNV-1a); an input whose
// first byte is 'D' (as the real files, "DFDATA") is written as it is, to fuzz the envelope too.
// A dataset that loads must save and load back equal.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "base/error.h"
#include "data/dataset.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const auto path = df::fuzz::temp_dir() / "input.dfdata";
  static const auto again_path = df::fuzz::temp_dir() / "again.dfdata";
  if (size > 0 && data[0] == 'D') {
    df::fuzz::write_bytes(path, data, size);
  } else {
    const std::uint8_t* payload = size ? data + 1 : data;
    const std::uint64_t n = size ? size - 1 : 0;
    std::string file(df::data::kDatasetMagic, sizeof(df::data::kDatasetMagic));
    const std::uint32_t version = df::data::kDatasetVersion;
    file.append(reinterpret_cast<const char*>(&version), 4);
    file.append(reinterpret_cast<const char*>(&n), 8);
    file.append(reinterpret_cast<const char*>(payload), n);
    const std::uint64_t sum = df::data::fnv1a64(payload, n);
    file.append(reinterpret_cast<const char*>(&sum), 8);
    df::fuzz::write_bytes(path, reinterpret_cast<const std::uint8_t*>(file.data()), file.size());
  }
  df::data::Dataset ds;
  try {
    ds = df::data::load_dataset(path);
  } catch (const df::Error&) {
    return 0;
  }
  try {
    df::data::save_dataset(again_path, ds);
    const df::data::Dataset back = df::data::load_dataset(again_path);
    if (!(back.header == ds.header) || back.pairs.size() != ds.pairs.size()) {
      std::fprintf(stderr, "dataset round trip differs\n");
      std::abort();
    }
  } catch (const df::Error& e) {
    std::fprintf(stderr, "a loaded dataset does not save and load back: %s\n", e.what());
    std::abort();
  }
  return 0;
}
