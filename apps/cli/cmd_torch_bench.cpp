// danceformer bench model [--size default|paper] [--beats N] [--repeats N] [--threads N]:
// speed of the two DanTrans networks (random init) with incremental generation, beside this
// machine's measured matrix-multiply rate (docs/MODEL.md).
#include <cstdio>
#include <memory>
#include <string>

#include "base/error.h"
#include "command.h"
#include "nn/bench.h"

namespace {

void setup_bench(CLI::App& app) {
  auto* bench = app.add_subcommand("bench", "Measure the speed of parts of the system");
  bench->require_subcommand(1);
  auto opts = std::make_shared<df::nn::BenchOptions>();
  auto* model = bench->add_subcommand(
      "model",
      "Stage 1 ms per beat and stage 2 ms per segment (incremental generation, random weights), "
      "parameters, FLOPs per step and the share of this machine's measured torch::mm rate");
  model->add_option("--size", opts->size, "Network size: default, paper or tiny")
      ->check(CLI::IsMember({"default", "paper", "tiny", "micro"}))
      ->capture_default_str();
  model->add_option("--beats", opts->beats, "Beats generated per timed run (stage 2: beats - 1 segments)")
      ->check(CLI::Range(2, 1000000))
      ->capture_default_str();
  model->add_option("--repeats", opts->repeats, "Timed runs; the best is reported")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  model->add_option("--threads", opts->threads, "Intra-op threads (0: all hardware threads)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  model->callback([opts] {
    const df::nn::BenchReport r = df::nn::run_model_bench(*opts);
    std::fputs(r.to_text().c_str(), stdout);
  });
}

}  // namespace

DANCEFORMER_COMMAND("bench", setup_bench);
