// Speed of the two networks (`danceformer bench model`), Torch-free header.
//
//   df::nn::BenchOptions o;  o.size = "paper";
//   df::nn::BenchReport r = df::nn::run_model_bench(o);
//   std::puts(r.to_text().c_str());
//
// Times incremental generation of random-initialised networks on random inputs, in eval mode,
// best of `repeats` runs, with LibTorch (DanTrans::generate) and with the Torch-free runtime
// that `generate` runs (same weights, same inputs, same run), and puts it beside the machine's measured
// matrix-multiply rate. FLOPs are counted analytically from the config (model_flops_per_step):
// 2 per multiply-add of every linear layer and attention product of one incremental step; the
// encoder's chunk-overlap recomputation is not counted.
#pragma once

#include <cstdint>
#include <string>

#include "base/error.h"
#include "model/config.h"

namespace df::nn {

using model::NetConfig;

struct BenchOptions {
  std::string size = "default";  // default | paper | tiny
  int beats = 256;               // beats generated per timed run (stage 2: beats - 1 segments)
  int repeats = 3;               // best of
  int threads = 0;               // 0: std::thread::hardware_concurrency()
  int matmul_n = 2048;           // the rate is measured on an n x n x n torch::mm

  // Throws df::usage_error naming the first bad field and its allowed range.
  void validate() const {
    if (size != "default" && size != "paper" && size != "tiny" && size != "micro")
      throw usage_error("bench options: size \"", size, "\" is not one of default, paper, tiny, micro");
    if (beats < 2) throw usage_error("bench options: beats (--beats) ", beats, " must be >= 2");
    if (repeats < 1) throw usage_error("bench options: repeats (--repeats) ", repeats, " must be >= 1");
    if (threads < 0) throw usage_error("bench options: threads (--threads) ", threads, " must be >= 0 (0: all cores)");
    if (matmul_n < 64) throw usage_error("bench options: matmul_n ", matmul_n, " must be >= 64");
  }
};

struct StageBench {
  std::int64_t parameters = 0;
  double ms_per_step = 0;       // best run / steps
  double flops_per_step = 0;    // model_flops_per_step
  double gflops = 0;            // flops_per_step / time per step
  double share_of_matmul = 0;   // gflops / the machine's matmul rate
  double total_s = 0;           // best run, seconds
  // The same network on the Torch-free runtime (model/runtime.h), best of `repeats`.
  double runtime_ms_per_step = 0;
  double runtime_total_s = 0;
};

struct BenchReport {
  BenchOptions options;
  int threads = 0;
  double matmul_gflops = 0;
  StageBench stage1, stage2;
  std::string to_text() const;
};

// Throws usage_error for a bad size or non-positive counts.
BenchReport run_model_bench(const BenchOptions& options);

// FLOPs of one incremental step of a network (decoder step + one encoder position).
double model_flops_per_step(const NetConfig& cfg);

// GFLOP/s of an n x n x n float torch::mm on the current thread count, best of `repeats`.
double measure_matmul_gflops(int n, int repeats);

}  // namespace df::nn
