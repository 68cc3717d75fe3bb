#include "nn/bench.h"

#include <ATen/Parallel.h>
#include <c10/util/Exception.h>

#include <chrono>
#include <cstdio>
#include <thread>

#include "base/error.h"
#include "model/runtime.h"
#include "nn/dantrans.h"
#include "nn/torch_model.h"

namespace df::nn {

using namespace df::model;  // the networks' config, formats and tensor table

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

double model_flops_per_step(const NetConfig& c) {
  // 2 FLOPs per multiply-add; attention over the keys one step sees.
  const double j = kNumJoints, f = c.joint_features, d = c.d_model;
  const double cin = c.decoder_input_per_joint() + c.noise_dim;
  const bool global = c.attention == Attention::kGlobal;
  const double w_enc = global ? 256 : c.window;    // keys per query (global: a 256-step song)
  const double w_self = global ? 128 : c.window;   // causal
  const double w_cross = w_enc;
  double enc = 2 * c.input_dim * d;
  enc += c.n_enc * (4 * 2 * d * d + 2 * 2 * d * w_enc + 2 * 2 * d * c.enc_ff);
  double dec = 0;
  if (c.variant == Variant::kLinear) {
    dec += 2 * j * cin * d;
    dec += c.n_dec * (4 * 2 * d * d + 2 * 2 * d * w_self +      // self-attention
                      4 * 2 * d * d + 2 * 2 * d * w_cross +     // cross (q, o, and k, v of one position)
                      2 * 2 * d * c.lin_ff);                    // feed-forward
    dec += 2 * d * c.output_dim();
  } else {
    const double gcn = 2 * (2 * j * j * f + 2 * j * f * f);
    dec += 2 * j * cin * f + (c.variant == Variant::kKpm ? 2 * 2 * j * f * f : gcn);
    const double ff = c.variant == Variant::kKpm ? c.kpm_blocks * 2 * 2 * j * f * f : gcn;
    dec += c.n_dec * (3 * 2 * j * f * f + 2 * 2 * j * f * w_self +      // structured self-attention
                      2 * j * f * f + 2 * 2 * d * j * f + 2 * 2 * j * f * w_cross +  // SMAM
                      ff);
    dec += c.task == Task::kCurves ? 2 * j * f * kCurveParamsPerJoint + 2 * f * kRootExtraParams
                                   : 2 * j * f * kKeyPosePerJoint;
  }
  return enc + dec;
}

double measure_matmul_gflops(int n, int repeats) {
  at::manual_seed(1);
  Tensor a = at::randn({n, n}), b = at::randn({n, n});
  Tensor c = at::mm(a, b);  // warm up
  double best = 1e30;
  for (int r = 0; r < std::max(1, repeats); ++r) {
    auto t0 = std::chrono::steady_clock::now();
    c = at::mm(a, b);
    best = std::min(best, seconds_since(t0));
  }
  return 2.0 * n * n * static_cast<double>(n) / best / 1e9;
}

BenchReport run_model_bench_impl(const BenchOptions& o);

BenchReport run_model_bench(const BenchOptions& o) {
  try {
    return run_model_bench_impl(o);
  } catch (const c10::Error& e) {
    throw internal_error("bench model: LibTorch error: ", e.what_without_backtrace());
  }
}

BenchReport run_model_bench_impl(const BenchOptions& o) {
  o.validate();
  BenchReport r;
  r.options = o;
  r.threads = o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  at::set_num_threads(r.threads);
  at::NoGradGuard no_grad;
  r.matmul_gflops = measure_matmul_gflops(o.matmul_n, 3);
  auto run = [&](Task task, StageBench& sb) {
    const NetConfig cfg = default_net_config(task, o.size);
    at::manual_seed(0);
    DanTrans net(cfg);
    net->eval();
    const int64_t steps = task == Task::kCurves ? o.beats - 1 : o.beats;
    Tensor x = at::randn({1, steps, cfg.input_dim});
    Tensor kp = task == Task::kCurves ? at::randn({1, steps + 1, kKeyPoseDim}) * 0.3 : Tensor();
    Tensor z = noise_for_seed(7, cfg.noise_dim);
    net->generate(x.narrow(1, 0, std::min<int64_t>(steps, 8)), z,
                  kp.defined() ? kp.narrow(1, 0, std::min<int64_t>(steps, 8) + 1) : kp);  // warm up
    double best = 1e30;
    for (int i = 0; i < o.repeats; ++i) {
      auto t0 = std::chrono::steady_clock::now();
      Tensor y = net->generate(x, z, kp);
      best = std::min(best, seconds_since(t0));
      if (y.size(1) != steps) throw internal_error("bench: generate returned ", y.size(1), " steps");
    }
    // The same weights on the Torch-free runtime (model/runtime.h), which `generate` runs.
    Model holder;
    holder.stage1 = net;
    const ModelFile file = to_model_file(holder);
    const NetRuntime rt(cfg, ModelView::of_unchecked(file), "stage1.");
    const Tensor xc = x.contiguous(), zc = z.contiguous(), kpc = kp.defined() ? kp.contiguous() : Tensor();
    double best_rt = 1e30;
    for (int i = 0; i < o.repeats; ++i) {
      auto t0 = std::chrono::steady_clock::now();
      const auto y = rt.generate(xc.data_ptr<float>(), steps, zc.data_ptr<float>(),
                                 kpc.defined() ? kpc.data_ptr<float>() : nullptr);
      best_rt = std::min(best_rt, seconds_since(t0));
      if (static_cast<int64_t>(y.size()) != steps * cfg.output_dim()) throw internal_error("bench: runtime output size");
    }
    sb.runtime_total_s = best_rt;
    sb.runtime_ms_per_step = best_rt * 1e3 / static_cast<double>(steps);
    sb.parameters = net->parameter_count();
    sb.total_s = best;
    sb.ms_per_step = best * 1e3 / static_cast<double>(steps);
    sb.flops_per_step = model_flops_per_step(cfg);
    sb.gflops = sb.flops_per_step / (best / static_cast<double>(steps)) / 1e9;
    sb.share_of_matmul = sb.gflops / r.matmul_gflops;
  };
  run(Task::kKeyPoses, r.stage1);
  run(Task::kCurves, r.stage2);
  return r;
}

std::string BenchReport::to_text() const {
  char buf[2048];
  const NetConfig c1 = default_net_config(Task::kKeyPoses, options.size);
  std::snprintf(
      buf, sizeof(buf),
      "model bench: size %s (d %d, F %d, N_enc %d, N_dec %d, window %d, %s attention, %s), "
      "%d threads, incremental generation, best of %d\n"
      "matmul rate: %.1f GFLOP/s (torch::mm %d x %d x %d, float32)\n"
      "stage   parameters  steps  total_s  ms/step  MFLOP/step  GFLOP/s  share_of_matmul\n"
      "1 beat  %10lld  %5d  %7.3f  %7.3f  %10.2f  %7.2f  %6.2f%%\n"
      "2 seg   %10lld  %5d  %7.3f  %7.3f  %10.2f  %7.2f  %6.2f%%\n"
      "Torch-free runtime (what generate runs), same weights, one thread:\n"
      "1 beat  ms/step %7.3f  GFLOP/s %7.2f  %.1fx LibTorch's speed\n"
      "2 seg   ms/step %7.3f  GFLOP/s %7.2f  %.1fx LibTorch's speed\n",
      options.size.c_str(), c1.d_model, c1.joint_features, c1.n_enc, c1.n_dec, c1.window,
      to_string(c1.attention).c_str(), to_string(c1.variant).c_str(), threads, options.repeats,
      matmul_gflops, options.matmul_n, options.matmul_n, options.matmul_n,
      static_cast<long long>(stage1.parameters), options.beats, stage1.total_s, stage1.ms_per_step,
      stage1.flops_per_step / 1e6, stage1.gflops, 100 * stage1.share_of_matmul,
      static_cast<long long>(stage2.parameters), options.beats - 1, stage2.total_s, stage2.ms_per_step,
      stage2.flops_per_step / 1e6, stage2.gflops, 100 * stage2.share_of_matmul,
      stage1.runtime_ms_per_step, stage1.flops_per_step / (stage1.runtime_ms_per_step * 1e6),
      stage1.ms_per_step / stage1.runtime_ms_per_step, stage2.runtime_ms_per_step,
      stage2.flops_per_step / (stage2.runtime_ms_per_step * 1e6), stage2.ms_per_step / stage2.runtime_ms_per_step);
  return buf;
}

}  // namespace df::nn
