// danceformer train --data FILE [--config FILE] [--out DIR] [--steps N] [--resume] ...:
// trains both DanTrans stages on a prepared dataset (docs/TRAINING.md). Progress on stderr,
// the log in DIR/train.log, checkpoints DIR/ckpt-*.dfckpt, the model DIR/model.dfm.
// Data parallel when launched with RANK / WORLD_SIZE / MASTER_ADDR / MASTER_PORT.
#include <cstdio>
#include <memory>
#include <string>

#include "base/error.h"
#include "command.h"
#include "train/trainer.h"

namespace {

void setup_train(CLI::App& app) {
  auto o = std::make_shared<df::train::TrainOptions>();
  auto data = std::make_shared<std::string>();
  auto config = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>("train-out");
  auto dump = std::make_shared<std::string>();
  auto seed = std::make_shared<std::uint64_t>(1);
  auto stage = std::make_shared<std::string>(df::train::to_string(o->stage));
  auto* c = app.add_subcommand("train",
                               "Train the two DanTrans stages on a prepared dataset (L2 + adversarial, Adam, "
                               "resumable checkpoints, data parallel over RANK/WORLD_SIZE processes)");
  c->add_option("--data", *data, "Prepared dataset (danceformer prepare ... --split ...)")->required();
  c->add_option("--config", *config, "Model config JSON (model/config.h); overrides --size/--variant/--attention");
  c->add_option("--out", *out, "Output folder: train.log, checkpoints, model.dfm")->capture_default_str();
  c->add_option("--steps", o->steps, "Total steps of the run (default 3000; on --resume the checkpoint's)");
  c->add_option("--until", o->until, "Stop after this step (one chunk of the run; the schedule keeps --steps)");
  c->add_flag("--resume", o->resume, "Continue from the newest valid checkpoint in --out");
  c->add_option("--stage", *stage, "Which stages to train: 1, 2 or both")
      ->check(CLI::IsMember({"1", "2", "both"}))
      ->capture_default_str();
  c->add_option("--variant", o->variant, "Decoder variant: kpm, linear, gnn, or curve_to_frames (the baseline: 60 fps poses from per-frame music windows recomputed from each pair's song; --crop then counts frames)")
      ->check(CLI::IsMember({"kpm", "linear", "gnn", "curve_to_frames"}))
      ->capture_default_str();
  c->add_option("--attention", o->attention, "Attention mask: global, local, gaussian, learned")
      ->check(CLI::IsMember({"global", "local", "gaussian", "learned"}))
      ->capture_default_str();
  c->add_option("--size", o->size, "Network size: tiny, default, paper")
      ->check(CLI::IsMember({"tiny", "default", "paper"}))
      ->capture_default_str();
  c->add_option("--seed", *seed, "Seed (initial weights, crops, noise, dropout)")->capture_default_str();
  c->add_option("--batch", o->batch, "Global batch: crops per step over all processes")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  c->add_option("--crop", o->crop, "Beats per crop (curve_to_frames: frames)")->check(CLI::Range(2, 4096))->capture_default_str();
  c->add_option("--lr", o->lr, "Initial learning rate (x0.1 at 1/3 and 2/3 of --steps)")->capture_default_str();
  c->add_option("--lambda-adv", o->lambda_adv, "Weight of the adversarial loss")->capture_default_str();
  c->add_option("--checkpoint-every", o->checkpoint_every, "Steps between checkpoints (0: only at the end)")
      ->check(CLI::Range(0, 100000000))
      ->capture_default_str();
  c->add_option("--val-every", o->val_every, "Steps between validations (0: only at the end)")
      ->check(CLI::Range(0, 100000000))
      ->capture_default_str();
  c->add_option("--log-every", o->log_every, "Steps between progress lines")
      ->check(CLI::Range(1, 100000000))
      ->capture_default_str();
  c->add_option("--threads", o->threads, "Intra-op threads (0: hardware threads / processes on this host)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  c->add_flag("--no-free-running-val{false}", o->free_running_val,
              "Skip the autoregressive generation of the val songs at validation");
  c->add_flag("--raw-targets{false}", o->normalize_targets,
              "Train on the raw targets (default: normalised per dimension, docs/TRAINING.md \"Recipe\")");
  c->add_flag("--no-mirror{false}", o->mirror, "Do not add the mirrored train dances");
  c->add_option("--sampled-passes", o->sampled_passes,
                "Scheduled-sampling passes of stage 1 before the trained pass (0: teacher forcing only)")
      ->check(CLI::Range(0, 16))
      ->capture_default_str();
  c->add_option("--sampled-max", o->sampled_max,
                "Scheduled sampling: share of steps fed the network's own prediction, reached at half the run")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  c->add_flag("--no-feedback{false}", o->stage1_feedback,
              "Stage 1 (and curve_to_frames) decoder without feedback of its previous output (docs/TRAINING.md \"Recipe\")");
  c->add_flag("--world-key-poses{false}", o->heading_key_poses,
              "Key poses with the root rotation and joint positions in world axes (default: the root's heading frame, docs/MODEL.md \"Key-pose frame\")");
  c->add_flag("--line-offsets{false}", o->spline_offsets,
              "Stage 2's inner-knot offsets from the straight line between keys (default: from the natural cubic spline through them, docs/MODEL.md \"Curve offsets\")");
  c->add_option("--key-grids", o->key_grids,
                "Also train on the grids of every 2nd .. K-th beat, as generate keys fast songs; stage 2 with curves fitted on them (docs/TRAINING.md \"Recipe\")")
      ->check(CLI::Range(1, 4))
      ->capture_default_str();
  c->add_flag("--dataset-features{false}", o->song_features,
              "Feed the raw music features (default: standardised over each song first, docs/MODEL.md \"Song-scoped features\")");
  c->add_flag("--batchnorm-batch-stats{false}", o->freeze_batchnorm,
              "Train BatchNorm with batch statistics (default: frozen at its running statistics, docs/TRAINING.md \"Recipe\")");
  c->add_option("--dropout", o->dropout, "Dropout of both networks (a fresh run; default: the size's, 0.1)")
      ->check(CLI::Range(0.0, 0.9));
  c->add_option("--lambda-motion", o->lambda_motion,
                "Weight of stage 1's motion loss (the size of each predicted step change against the data's)")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  c->add_option("--lambda-offsets", o->lambda_offsets,
                "Weight of stage 2's offset loss (the size of each predicted inner-knot offset against the labels'; 0: off)")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  c->add_flag("--offsets-coarse-only", o->offsets_coarse_only,
              "The offset loss on the coarser key grids' segments only (needs --key-grids above 1)");
  c->add_option("--throttle-ms", o->throttle_ms, "Test aid: sleep this long after every step")->group("");
  c->add_option("--dump-params", *dump, "Test aid: every rank writes FILE.rank<r> at the end")->group("");
  c->callback([=] {
    o->data = *data;
    o->config_file = *config;
    o->out_dir = *out;
    o->dump_params = *dump;
    o->seed = *seed;
    o->stage = df::train::stages_from_string(*stage);
    o->progress = [](const std::string& line) {
      std::fprintf(stderr, "%s\n", line.c_str());
      std::fflush(stderr);
    };
    const df::train::TrainResult r = df::train::train(*o);
    if (!r.model_file.empty())
      std::printf("model %s\n", r.model_file.string().c_str());
    std::printf("steps %lld..%lld  %.3f steps/s  %.2f samples/s\n", static_cast<long long>(r.start_step),
                static_cast<long long>(r.end_step), r.steps_per_s, r.samples_per_s);
  });
}

}  // namespace

DANCEFORMER_COMMAND("train", setup_train);
