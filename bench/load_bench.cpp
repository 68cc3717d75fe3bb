// Model load: the shipped model file (models/danceformer-default.dfm) from disk to a Generator
// ready to run, and its parts, against a plain read of the same file.
//   build/bin/bench_load [--benchmark_filter=...]   (run from anywhere: the path is the checkout's)
#include <benchmark/benchmark.h>

#include <filesystem>

#include "base/crc32.h"
#include "base/file.h"
#include "model/generator.h"
#include "model/model_file.h"

namespace {

using namespace df;

const std::filesystem::path& model_path() {
  static const std::filesystem::path p = std::filesystem::path(DANCEFORMER_SOURCE_DIR) / "models/danceformer-default.dfm";
  return p;
}

// Baseline: the file's bytes into memory, nothing else.
void BM_ReadFileBytes(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(read_file_bytes(model_path()).size());
}
BENCHMARK(BM_ReadFileBytes)->Unit(benchmark::kMillisecond);

void BM_Crc32(benchmark::State& state) {
  const auto bytes = read_file_bytes(model_path());
  for (auto _ : state) benchmark::DoNotOptimize(crc32(bytes.data(), bytes.size()));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * bytes.size()));
}
BENCHMARK(BM_Crc32)->Unit(benchmark::kMillisecond);

// Read, check (magic, header, CRC, config, tensor list, finite values).
void BM_ReadModelFile(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(model::read_model_file(model_path()).tensors.size());
}
BENCHMARK(BM_ReadModelFile)->Unit(benchmark::kMillisecond);

// What `generate` does before the first step: the file to both stages' runtimes.
void BM_GeneratorLoad(benchmark::State& state) {
  for (auto _ : state) {
    model::Generator g(model_path());
    benchmark::DoNotOptimize(g.parameter_count(1));
  }
}
BENCHMARK(BM_GeneratorLoad)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
