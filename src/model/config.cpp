#include "model/config.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <nlohmann/json.hpp>

#include "base/error.h"

namespace df::model {

using nlohmann::json;

std::string to_string(ModelKind k) {
  switch (k) {
    case ModelKind::kDanceformer: return "danceformer";
    case ModelKind::kCurveToFrames: return "curve_to_frames";
  }
  return "?";
}
std::string to_string(Task t) {
  switch (t) {
    case Task::kKeyPoses: return "key_poses";
    case Task::kCurves: return "curves";
    case Task::kCurveToFrames: return "curve_to_frames";
  }
  return "?";
}
std::string to_string(Attention a) {
  switch (a) {
    case Attention::kGlobal: return "global";
    case Attention::kLocal: return "local";
    case Attention::kGaussian: return "gaussian";
    case Attention::kLearned: return "learned";
  }
  return "?";
}
std::string to_string(Variant v) {
  switch (v) {
    case Variant::kKpm: return "kpm";
    case Variant::kLinear: return "linear";
    case Variant::kGnn: return "gnn";
  }
  return "?";
}

ModelKind model_kind_from_string(const std::string& s) {
  for (ModelKind k : {ModelKind::kDanceformer, ModelKind::kCurveToFrames})
    if (to_string(k) == s) return k;
  throw model_error("kind '", s, "' is neither danceformer nor curve_to_frames");
}
Task task_from_string(const std::string& s) {
  for (Task t : {Task::kKeyPoses, Task::kCurves, Task::kCurveToFrames})
    if (to_string(t) == s) return t;
  throw model_error("unknown task '", s, "' (key_poses, curves, curve_to_frames)");
}
Attention attention_from_string(const std::string& s) {
  for (Attention a : {Attention::kGlobal, Attention::kLocal, Attention::kGaussian, Attention::kLearned})
    if (to_string(a) == s) return a;
  throw model_error("unknown attention '", s, "' (global, local, gaussian, learned)");
}
Variant variant_from_string(const std::string& s) {
  for (Variant v : {Variant::kKpm, Variant::kLinear, Variant::kGnn})
    if (to_string(v) == s) return v;
  throw model_error("unknown variant '", s, "' (kpm, linear, gnn)");
}

int NetConfig::output_dim() const { return task == Task::kCurves ? kCurveParamDim : kKeyPoseDim; }

int NetConfig::decoder_input_per_joint() const {
  return task == Task::kCurves ? kCurveParamsPerJoint + kRootExtraParams + 2 * kKeyPosePerJoint
                               : kKeyPosePerJoint;
}

int NetConfig::half_window() const {
  return attention == Attention::kGlobal ? -1 : (window - 1) / 2;
}

void NetConfig::validate(const std::string& what) const {
  auto need = [&](bool ok, const char* field, const std::string& rule) {
    if (!ok) throw model_error(what, ": ", field, " ", rule);
  };
  need(input_dim >= 1 && input_dim <= 4096, "input_dim", "must be in [1, 4096]");
  need(d_model >= 1 && d_model <= 8192, "d_model", "must be in [1, 8192]");
  need(enc_heads >= 1 && d_model % enc_heads == 0, "enc_heads", "must divide d_model");
  need(enc_ff >= 1 && enc_ff <= 65536, "enc_ff", "must be in [1, 65536]");
  need(n_enc >= 0 && n_enc <= 64, "n_enc", "must be in [0, 64]");
  need(joint_features >= 1 && joint_features <= 4096, "joint_features", "must be in [1, 4096]");
  need(n_dec >= 1 && n_dec <= 64, "n_dec", "must be in [1, 64]");
  need(kpm_blocks >= 1 && kpm_blocks <= 16, "kpm_blocks", "must be in [1, 16]");
  need(lin_heads >= 1 && d_model % lin_heads == 0, "lin_heads", "must divide d_model");
  need(lin_ff >= 1 && lin_ff <= 65536, "lin_ff", "must be in [1, 65536]");
  need(noise_dim >= 0 && noise_dim <= 4096, "noise_dim", "must be in [0, 4096]");
  need(window >= 1 && window % 2 == 1 && window <= 4097, "window", "must be odd and in [1, 4097]");
  need(std::isfinite(gaussian_sigma) && gaussian_sigma >= 1e-3 && gaussian_sigma <= 1e6, "gaussian_sigma",
       "must be in [0.001, 1e6] steps");
  need(std::isfinite(dropout) && dropout >= 0 && dropout < 1, "dropout", "must be in [0, 1)");
  need(disc_hidden >= 1 && disc_hidden <= 65536, "disc_hidden", "must be in [1, 65536]");
  if (task == Task::kCurveToFrames)
    need(variant == Variant::kLinear, "variant", "must be 'linear' for the curve_to_frames baseline");
}

void FeatureStats::validate(int dim, const std::string& what) const {
  if (mean.empty() && std.empty()) return;
  if (static_cast<int>(mean.size()) != dim || static_cast<int>(std.size()) != dim)
    throw model_error(what, ": feature statistics have ", mean.size(), " means and ", std.size(),
                      " stds, the network reads ", dim, " inputs");
  for (int i = 0; i < dim; ++i) {
    if (!std::isfinite(mean[i]) || !std::isfinite(std[i]) || !(std[i] > 0))
      throw model_error(what, ": feature statistic ", i, " is not finite or has std <= 0");
  }
}

void ModelConfig::validate(const std::string& what) const {
  const Task t1 = has_stage2() ? Task::kKeyPoses : Task::kCurveToFrames;
  if (stage1.task != t1)
    throw model_error(what, ": stage1.task is ", to_string(stage1.task), ", expected ", to_string(t1));
  stage1.validate(what + " stage1");
  // The features the generator feeds are fixed by the task (audio/features.h).
  const int dim1 = has_stage2() ? audio::kStepFeatureDim : audio::kFrameFeatureDim;
  if (stage1.input_dim != dim1)
    throw model_error(what, ": stage1.input_dim is ", stage1.input_dim, ", the ", to_string(t1), " features have ", dim1);
  stats1.validate(stage1.input_dim, what + " stage1");
  targets1.validate(stage1.output_dim(), what + " stage1 targets");
  if (has_stage2()) {
    if (stage2.task != Task::kCurves)
      throw model_error(what, ": stage2.task is ", to_string(stage2.task), ", expected curves");
    stage2.validate(what + " stage2");
    if (stage2.input_dim != audio::kStepFeatureDim)
      throw model_error(what, ": stage2.input_dim is ", stage2.input_dim, ", the segment features have ",
                        audio::kStepFeatureDim);
    stats2.validate(stage2.input_dim, what + " stage2");
    targets2.validate(stage2.output_dim(), what + " stage2 targets");
  }
  energy.validate(what + " energy");
  if (energy.enabled() && !has_stage2()) throw model_error(what, ": energy calibration needs a two-stage model");
  const bool offset_gains = energy.offset_gain != 1 || energy.coarse_offset_gain != 1;
  if (offset_gains && !energy.enabled())
    throw model_error(what, ": energy offset_gain / coarse_offset_gain other than 1 without a calibration (pairs 0)");
  if (offset_gains && targets2.mean.empty())
    throw model_error(what, ": energy offset_gain / coarse_offset_gain scale stage 2's offsets about the labels' mean: "
                      "the model has no label statistics (targets2)");
}

void EnergyCalibration::validate(const std::string& what) const {
  if (pairs < 0) throw model_error(what, ": pairs must be >= 0, got ", pairs);
  if (!std::isfinite(log_scale) || std::abs(log_scale) > 10)
    throw model_error(what, ": log_scale must be finite and within [-10, 10], got ", log_scale);
  if (!std::isfinite(exponent) || exponent < 0 || exponent > 4)
    throw model_error(what, ": exponent must be within [0, 4], got ", exponent);
  if (!std::isfinite(local_exponent) || local_exponent < 0 || local_exponent > 4)
    throw model_error(what, ": local_exponent must be within [0, 4], got ", local_exponent);
  if (!std::isfinite(max_gain) || max_gain < 1 || max_gain > 10)
    throw model_error(what, ": max_gain must be within [1, 10], got ", max_gain);
  for (const auto& [name, g] : {std::pair{"offset_gain", offset_gain}, std::pair{"coarse_offset_gain", coarse_offset_gain}})
    if (!std::isfinite(g) || g < kMinOffsetGain || g > kMaxOffsetGain)
      throw model_error(what, ": ", name, " must be within [", kMinOffsetGain, ", ", kMaxOffsetGain, "], got ", g);
  if (!(coarse_pulse_depth >= 0 && coarse_pulse_depth <= curves::kMaxPulseDepth))
    throw model_error(what, ": coarse_pulse_depth must be within [0, ", curves::kMaxPulseDepth, "], got ",
                      coarse_pulse_depth);
  if (coarse_pulse_depth > 0 && pairs == 0)
    throw model_error(what, ": coarse_pulse_depth other than 0 without a calibration (pairs 0)");
}

NetConfig default_net_config(Task task, const std::string& size) {
  NetConfig c;
  c.task = task;
  if (task == Task::kCurveToFrames) {
    c.input_dim = audio::kFrameFeatureDim;
    c.variant = Variant::kLinear;
  }
  if (size == "default") {
    // defaults above: d 128, F 32, N_enc 2, N_dec 2
  } else if (size == "paper") {
    // ref: paper "Implementation Details" (d 256), "KPM" (F 64), "Network Structure" (N = 6)
    c.d_model = 256;
    c.enc_heads = 8;
    c.enc_ff = 1024;
    c.n_enc = 2;
    c.joint_features = 64;
    c.n_dec = 6;
    c.lin_heads = 8;
    c.lin_ff = 1024;
    c.noise_dim = 32;
    c.disc_hidden = 256;
  } else if (size == "tiny") {
    c.d_model = 16;
    c.enc_heads = 2;
    c.enc_ff = 32;
    c.n_enc = 1;
    c.joint_features = 8;
    c.n_dec = 1;
    c.lin_heads = 2;
    c.lin_ff = 32;
    c.noise_dim = 4;
    c.window = 5;
    c.disc_hidden = 16;
  } else if (size == "micro") {
    // The smallest networks (fuzz seeds, docs/HARDENING.md): a few thousand weights.
    c.d_model = 4;
    c.enc_heads = 1;
    c.enc_ff = 4;
    c.n_enc = 1;
    c.joint_features = 2;
    c.n_dec = 1;
    c.kpm_blocks = 1;
    c.lin_heads = 1;
    c.lin_ff = 4;
    c.noise_dim = 2;
    c.window = 3;
    c.disc_hidden = 4;
  } else {
    throw usage_error("unknown model size '", size, "' (default, paper, tiny, micro)");
  }
  return c;
}

ModelConfig default_model_config(const std::string& size) {
  ModelConfig m;
  m.stage1 = default_net_config(Task::kKeyPoses, size);
  m.stage2 = default_net_config(Task::kCurves, size);
  m.key_pose_frame = KeyPoseFrame::kHeading;
  m.curve_offsets = CurveOffsetBase::kSpline;
  m.rotation_signs = RotationSigns::kHemisphere;
  m.feature_scope = FeatureScope::kSong;
  return m;
}

namespace {

json net_to_json(const NetConfig& c) {
  return json{{"task", to_string(c.task)},
              {"input_dim", c.input_dim},
              {"d_model", c.d_model},
              {"enc_heads", c.enc_heads},
              {"enc_ff", c.enc_ff},
              {"n_enc", c.n_enc},
              {"joint_features", c.joint_features},
              {"n_dec", c.n_dec},
              {"kpm_blocks", c.kpm_blocks},
              {"lin_heads", c.lin_heads},
              {"lin_ff", c.lin_ff},
              {"noise_dim", c.noise_dim},
              {"attention", to_string(c.attention)},
              {"window", c.window},
              {"gaussian_sigma", c.gaussian_sigma},
              {"variant", to_string(c.variant)},
              {"dropout", c.dropout},
              {"disc_hidden", c.disc_hidden},
              {"feedback", c.feedback}};
}

template <typename T>
void get_field(const json& j, const char* key, T& out, const std::string& what) {
  auto it = j.find(key);
  if (it == j.end()) return;
  if constexpr (std::is_same_v<T, bool>) {
    if (!it->is_boolean()) throw model_error(what, ": field '", key, "' must be true or false, got ", it->dump());
    out = it->get<bool>();
  } else if constexpr (std::is_integral_v<T>) {
    // An integer field takes a JSON integer in T's range only: converting 1e10 or 5.9 would be
    // undefined or silently truncating (docs/HARDENING.md).
    if (!it->is_number_integer() || (it->is_number_unsigned() && it->get<std::uint64_t>() > (1ull << 62)))
      throw model_error(what, ": field '", key, "' must be an integer, got ", it->dump());
    const auto v = it->get<std::int64_t>();
    if (v < std::numeric_limits<T>::min() || v > std::numeric_limits<T>::max())
      throw model_error(what, ": field '", key, "' is out of range (", v, ")");
    out = static_cast<T>(v);
  } else {
    try {
      out = it->get<T>();
    } catch (const json::exception& e) {
      throw model_error(what, ": field '", key, "' has the wrong type (", e.what(), ")");
    }
  }
}

NetConfig net_from_json(const json& j, const std::string& what) {
  if (!j.is_object()) throw model_error(what, ": a network config must be a JSON object");
  static const char* kKeys[] = {"task", "input_dim", "d_model", "enc_heads", "enc_ff", "n_enc",
                                "joint_features", "n_dec", "kpm_blocks", "lin_heads", "lin_ff",
                                "noise_dim", "attention", "window", "gaussian_sigma", "variant",
                                "dropout", "disc_hidden", "feedback"};
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool known = false;
    for (const char* k : kKeys) known = known || it.key() == k;
    if (!known) throw model_error(what, ": unknown config field '", it.key(), "'");
  }
  NetConfig c;
  std::string s;
  if (j.contains("task")) {
    get_field(j, "task", s, what);
    c.task = task_from_string(s);
  }
  get_field(j, "input_dim", c.input_dim, what);
  get_field(j, "d_model", c.d_model, what);
  get_field(j, "enc_heads", c.enc_heads, what);
  get_field(j, "enc_ff", c.enc_ff, what);
  get_field(j, "n_enc", c.n_enc, what);
  get_field(j, "joint_features", c.joint_features, what);
  get_field(j, "n_dec", c.n_dec, what);
  get_field(j, "kpm_blocks", c.kpm_blocks, what);
  get_field(j, "lin_heads", c.lin_heads, what);
  get_field(j, "lin_ff", c.lin_ff, what);
  get_field(j, "noise_dim", c.noise_dim, what);
  if (j.contains("attention")) {
    get_field(j, "attention", s, what);
    c.attention = attention_from_string(s);
  }
  get_field(j, "window", c.window, what);
  get_field(j, "gaussian_sigma", c.gaussian_sigma, what);
  if (j.contains("variant")) {
    get_field(j, "variant", s, what);
    c.variant = variant_from_string(s);
  }
  get_field(j, "dropout", c.dropout, what);
  get_field(j, "disc_hidden", c.disc_hidden, what);
  get_field(j, "feedback", c.feedback, what);
  return c;
}

json stats_to_json(const FeatureStats& s) { return json{{"mean", s.mean}, {"std", s.std}}; }

FeatureStats stats_from_json(const json& j, const std::string& what) {
  FeatureStats s;
  if (!j.is_object()) throw model_error(what, ": feature statistics must be a JSON object");
  get_field(j, "mean", s.mean, what);
  get_field(j, "std", s.std, what);
  return s;
}

json parse(const std::string& text, const std::string& what) {
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    throw model_error(what, ": config is not valid JSON (", e.what(), ")");
  }
}

}  // namespace

std::string to_json_text(const NetConfig& c) { return net_to_json(c).dump(); }

std::string to_json_text(const ModelConfig& c) {
  json j{{"kind", to_string(c.kind)},
         {"key_pose_frame", c.key_pose_frame == KeyPoseFrame::kHeading ? "heading" : "world"},
         {"rotation_signs", c.rotation_signs == RotationSigns::kHemisphere ? "hemisphere" : "as_given"},
         {"feature_scope", c.feature_scope == FeatureScope::kSong ? "song" : "dataset"},
         {"stage1", net_to_json(c.stage1)},
         {"stats1", stats_to_json(c.stats1)},
         {"notes", c.notes}};
  if (!c.targets1.mean.empty()) j["targets1"] = stats_to_json(c.targets1);
  if (c.has_stage2()) {
    j["stage2"] = net_to_json(c.stage2);
    j["curve_offsets"] = c.curve_offsets == CurveOffsetBase::kSpline ? "spline" : "line";
    j["stats2"] = stats_to_json(c.stats2);
    if (!c.targets2.mean.empty()) j["targets2"] = stats_to_json(c.targets2);
    if (c.energy.enabled()) {
      j["energy"] = json{{"log_scale", c.energy.log_scale}, {"exponent", c.energy.exponent},
                         {"local_exponent", c.energy.local_exponent},
                         {"max_gain", c.energy.max_gain}, {"pairs", c.energy.pairs}, {"split", c.energy.split}};
      // Written only where it acts, so that a model without it keeps its bytes.
      if (c.energy.offset_gain != 1) j["energy"]["offset_gain"] = c.energy.offset_gain;
      if (c.energy.coarse_offset_gain != 1) j["energy"]["coarse_offset_gain"] = c.energy.coarse_offset_gain;
      if (c.energy.coarse_pulse_depth != 0) j["energy"]["coarse_pulse_depth"] = c.energy.coarse_pulse_depth;
    }
  }
  return j.dump();
}

NetConfig net_config_from_json_text(const std::string& text, const std::string& what) {
  return net_from_json(parse(text, what), what);
}

ModelConfig model_config_from_json_text(const std::string& text, const std::string& what) {
  json j = parse(text, what);
  if (!j.is_object()) throw model_error(what, ": model config must be a JSON object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    static const char* kKeys[] = {"kind", "key_pose_frame", "rotation_signs", "feature_scope", "curve_offsets", "notes", "stage1", "stats1", "targets1", "stage2", "stats2", "targets2", "energy"};
    bool known = false;
    for (const char* k : kKeys) known = known || it.key() == k;
    if (!known) throw model_error(what, ": unknown config field '", it.key(), "'");
  }
  ModelConfig m;
  if (j.contains("kind")) {
    std::string kind;
    get_field(j, "kind", kind, what);
    try {
      m.kind = model_kind_from_string(kind);
    } catch (const Error& e) {
      throw model_error(what, ": ", e.what());
    }
  }
  get_field(j, "notes", m.notes, what);
  std::string frame = "world";
  get_field(j, "key_pose_frame", frame, what);
  if (frame != "world" && frame != "heading")
    throw model_error(what, ": 'key_pose_frame' must be \"world\" or \"heading\", not \"", frame, "\"");
  m.key_pose_frame = frame == "heading" ? KeyPoseFrame::kHeading : KeyPoseFrame::kWorld;
  std::string signs = "as_given";
  get_field(j, "rotation_signs", signs, what);
  if (signs != "as_given" && signs != "hemisphere")
    throw model_error(what, ": 'rotation_signs' must be \"as_given\" or \"hemisphere\", not \"", signs, "\"");
  m.rotation_signs = signs == "hemisphere" ? RotationSigns::kHemisphere : RotationSigns::kAsGiven;
  std::string scope = "dataset";
  get_field(j, "feature_scope", scope, what);
  if (scope != "dataset" && scope != "song")
    throw model_error(what, ": 'feature_scope' must be \"dataset\" or \"song\", not \"", scope, "\"");
  m.feature_scope = scope == "song" ? FeatureScope::kSong : FeatureScope::kDataset;
  if (!j.contains("stage1")) throw model_error(what, ": config has no 'stage1'");
  m.stage1 = net_from_json(j["stage1"], what + " stage1");
  if (j.contains("stats1")) m.stats1 = stats_from_json(j["stats1"], what + " stats1");
  if (j.contains("targets1")) m.targets1 = stats_from_json(j["targets1"], what + " targets1");
  if (m.has_stage2()) {
    if (!j.contains("stage2")) throw model_error(what, ": config has no 'stage2'");
    m.stage2 = net_from_json(j["stage2"], what + " stage2");
    std::string offsets = "line";
    get_field(j, "curve_offsets", offsets, what);
    if (offsets != "line" && offsets != "spline")
      throw model_error(what, ": 'curve_offsets' must be \"line\" or \"spline\", not \"", offsets, "\"");
    m.curve_offsets = offsets == "spline" ? CurveOffsetBase::kSpline : CurveOffsetBase::kLine;
    if (j.contains("stats2")) m.stats2 = stats_from_json(j["stats2"], what + " stats2");
    if (j.contains("targets2")) m.targets2 = stats_from_json(j["targets2"], what + " targets2");
    if (j.contains("energy")) {
      const json& e = j["energy"];
      const std::string w = what + " energy";
      if (!e.is_object()) throw model_error(w, ": must be a JSON object");
      for (auto it = e.begin(); it != e.end(); ++it) {
        static const char* kEnergyKeys[] = {"log_scale", "exponent", "local_exponent", "max_gain", "offset_gain", "coarse_offset_gain", "coarse_pulse_depth", "pairs", "split"};
        if (std::find(std::begin(kEnergyKeys), std::end(kEnergyKeys), it.key()) == std::end(kEnergyKeys))
          throw model_error(w, ": unknown field '", it.key(), "'");
      }
      for (const char* required : {"log_scale", "exponent", "pairs"})
        if (!e.contains(required)) throw model_error(w, ": missing field '", required, "'");
      get_field(e, "log_scale", m.energy.log_scale, w);
      get_field(e, "local_exponent", m.energy.local_exponent, w);
      get_field(e, "exponent", m.energy.exponent, w);
      get_field(e, "max_gain", m.energy.max_gain, w);
      get_field(e, "offset_gain", m.energy.offset_gain, w);
      get_field(e, "coarse_offset_gain", m.energy.coarse_offset_gain, w);
      get_field(e, "coarse_pulse_depth", m.energy.coarse_pulse_depth, w);
      get_field(e, "pairs", m.energy.pairs, w);
      get_field(e, "split", m.energy.split, w);
      if (m.energy.pairs < 1) throw model_error(w, ": pairs must be >= 1, got ", m.energy.pairs);
    }
  } else if (j.contains("stage2") || j.contains("stats2") || j.contains("targets2") || j.contains("energy")) {
    throw model_error(what, ": a ", to_string(m.kind), " model has one network: 'stage2' / 'stats2' / 'targets2' / 'energy' do not belong");
  }
  return m;
}

}  // namespace df::model
