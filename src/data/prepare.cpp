#include "data/prepare.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "audio/audio.h"
#include "audio/beats.h"
#include "audio/features.h"
#include "base/error.h"
#include "base/json_file.h"
#include "base/file.h"
#include "base/log.h"
#include "io/motion_io.h"

namespace df::data {

namespace fs = std::filesystem;

SourceFormat parse_source_format(std::string_view name) {
  if (name == "dwm") return SourceFormat::kDwm;
  if (name == "phantomdance") return SourceFormat::kPhantomDance;
  if (name == "aist") return SourceFormat::kAist;
  if (name == "bvh") return SourceFormat::kBvh;
  throw usage_error("--format: unknown format \"", name, "\" (one of dwm, phantomdance, aist, bvh)");
}

std::string_view source_format_name(SourceFormat f) {
  switch (f) {
    case SourceFormat::kDwm: return "dwm";
    case SourceFormat::kPhantomDance: return "phantomdance";
    case SourceFormat::kAist: return "aist";
    case SourceFormat::kBvh: return "bvh";
  }
  return "?";
}

namespace {

bool is_audio_ext(const std::string& ext) {
  return ext == "wav" || ext == "mp3" || ext == "ogg" || ext == "flac" || ext == "opus";
}

std::string dwm_style(const std::string& name) {
  // DANCE_<letter>_<n>: C chacha, R rumba, T tango, W waltz (index.csv).
  if (name.size() > 7 && name.rfind("DANCE_", 0) == 0 && name[7] == '_') {
    switch (name[6]) {
      case 'C': return "chacha";
      case 'R': return "rumba";
      case 'T': return "tango";
      case 'W': return "waltz";
    }
  }
  return "";
}

// The AIST++ music id of a sequence name (5th "_" field starting with 'm'), or "".
std::string aist_music_id(const std::string& seq) {
  std::vector<std::string> parts;
  std::stringstream ss(seq);
  for (std::string p; std::getline(ss, p, '_');) parts.push_back(p);
  if (parts.size() >= 5 && !parts[4].empty() && parts[4][0] == 'm') return parts[4];
  return "";
}

InputStamp stamp_of(const fs::path& p) {
  InputStamp s;
  s.path = fs::absolute(p).lexically_normal().string();
  std::error_code ec;
  s.size_bytes = fs::file_size(p, ec);
  if (ec) s.size_bytes = 0;
  const auto t = fs::last_write_time(p, ec);
  s.mtime_ns = ec ? 0
                  : std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
  return s;
}

// Every setting that changes the prepared values is in this string, so that a cache made with
// other settings is rebuilt. data_version 2: the beat tracker with latency correction and
// fractional tempo (docs/AUDIO.md) and the fit's start points and robust loss;
// data_version 3: the per-frame floor of the Dance with Melody retargeting (docs/DATA.md "Floor").
std::string options_string(const PrepareOptions& o, bool align) {
  std::ostringstream os;
  os.precision(17);
  os << "data_version=3 format=" << source_format_name(o.format) << " align=" << align
     << " scale=[" << o.alignment.min_scale << "," << o.alignment.max_scale << ","
     << o.alignment.scale_step << "] offset=" << o.alignment.max_offset_s << "/"
     << o.alignment.offset_step_s << " sigma=" << o.alignment.sigma_s
     << " fit_tcb=" << o.fit.fit_tcb << " iters=" << o.fit.max_iterations
     << " margin=" << o.fit.knot_margin << " tol=" << o.fit.relative_tolerance
     << " two_starts=" << o.fit.two_starts << " huber=" << o.fit.huber_k << "/" << o.fit.huber_floor
     << " floor=" << o.retarget.floor_to_zero << "/" << o.retarget.floor_window_s << "/"
     << o.retarget.floor_percentile << "/" << o.retarget.floor_smooth_s;
  return os.str();
}

bool align_of(const PrepareOptions& o) { return o.align.value_or(o.format == SourceFormat::kDwm); }

}  // namespace

std::vector<PairSource> discover_pairs(SourceFormat format, const fs::path& dir,
                                       std::vector<std::string>* unpaired) {
  if (!fs::is_directory(dir)) throw input_error(dir.string(), ": not a directory");
  std::vector<PairSource> out;
  if (format == SourceFormat::kDwm) {
    for (const auto& e : fs::directory_iterator(dir)) {
      if (!e.is_directory()) continue;
      PairSource p;
      p.name = e.path().filename().string();
      p.motion = e.path();
      p.audio = e.path() / "audio.mp3";
      p.style = dwm_style(p.name);
      out.push_back(std::move(p));
    }
  } else {
    const std::string motion_ext = format == SourceFormat::kPhantomDance ? "json"
                                   : format == SourceFormat::kAist       ? "pkl"
                                                                         : "bvh";
    std::map<std::string, fs::path> motions, audios;
    for (const auto& e : fs::recursive_directory_iterator(dir)) {
      if (!e.is_regular_file()) continue;
      const std::string ext = lower_extension(e.path());
      const std::string stem = e.path().stem().string();
      if (ext == motion_ext) motions[stem] = e.path();
      else if (is_audio_ext(ext)) audios[stem] = e.path();
    }
    std::set<std::string> used_audio;
    for (const auto& [name, path] : motions) {
      auto it = audios.find(name);
      if (it == audios.end() && format == SourceFormat::kAist) it = audios.find(aist_music_id(name));
      if (it == audios.end()) {
        if (unpaired) unpaired->push_back(path.string() + ": no matching music file");
        continue;
      }
      used_audio.insert(it->first);
      out.push_back({name, path, it->second, ""});
    }
    if (unpaired) {
      for (const auto& [name, path] : audios) {
        if (!used_audio.count(name)) unpaired->push_back(path.string() + ": no matching motion file");
      }
    }
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  return out;
}

std::map<std::string, std::string> read_split_file(const fs::path& path) {
  const nlohmann::json j = read_json_file(path);
  if (!j.is_object()) throw input_error(path.string(), ": expected {\"train\": [...], \"val\": [...]}");
  std::map<std::string, std::string> out;
  for (const std::string key : {"train", "val", "test"}) {
    if (!j.contains(key)) continue;
    if (!j[key].is_array()) throw input_error(path.string(), ": \"", key, "\" must be a list of names");
    for (const auto& n : j[key]) {
      if (!n.is_string()) throw input_error(path.string(), ": \"", key, "\" holds a non-string name");
      const std::string name = n.get<std::string>();
      if (!out.emplace(name, key).second) {
        throw input_error(path.string(), ": \"", name, "\" is listed twice");
      }
    }
  }
  return out;
}

namespace {

// The pair's motion (retargeted for Dance with Melody, with its quality in rec and rep, and its
// nominal start), sign-canonicalised.
motion::MotionClip read_pair_motion(const PairSource& src, const PrepareOptions& o, PairRecord& rec, PairReport& rep) {
  motion::MotionClip clip;
  if (o.format == SourceFormat::kDwm) {
    const DwmSequence seq = read_dwm_sequence(src.motion);
    RetargetResult rt = retarget_dwm(seq, o.retarget);
    const RetargetReport q = evaluate_retarget(seq, rt);
    rec.retarget_angle_deg = q.mean_bone_angle_deg;
    rec.retarget_position_mm = q.mean_position_error_mm;
    rep.retarget_angle_deg = q.mean_bone_angle_deg;
    rep.retarget_position_mm = q.mean_position_error_mm;
    rep.retarget_frame_scaled_mm = q.mean_position_error_frame_scaled_mm;
    rec.nominal_start_s = seq.nominal_start_s();
    clip = std::move(rt.clip);
  } else {
    const io::MotionFormat f = o.format == SourceFormat::kPhantomDance ? io::MotionFormat::kPhantomDance
                               : o.format == SourceFormat::kAist       ? io::MotionFormat::kAist
                                                                       : io::MotionFormat::kBvh;
    if (!fs::is_regular_file(src.motion)) throw input_error(src.motion.string(), ": missing file");
    clip = io::read_motion(src.motion, f);
    clip.validate(src.motion.string());
  }
  clip.canonicalize_signs();
  return clip;
}

// The song beats inside the aligned motion's span (song time, returned) and the same in pair time
// (rec.beat_times_s); throws input_error for fewer than two.
std::vector<double> covered_beats(const std::vector<double>& beats_s, double span_s, const PairSource& src,
                                  PairRecord& rec) {
  std::vector<double> song_beats;
  for (double b : beats_s) {
    const double t = b - rec.motion_start_s;
    if (t >= 0 && t <= span_s) {
      song_beats.push_back(b);
      rec.beat_times_s.push_back(t);
    }
  }
  if (rec.beat_times_s.size() < 2) {
    throw input_error(src.motion.string(), ": motion shorter than two beats (", span_s, " s covers ",
                      rec.beat_times_s.size(), " of the song's beats)");
  }
  return song_beats;
}

}  // namespace

PairRecord prepare_pair(const PairSource& src, const PrepareOptions& o, PairReport* report) {
  const auto t0 = std::chrono::steady_clock::now();
  o.validate();
  PairRecord rec;
  rec.name = src.name;
  rec.style = src.style;
  rec.motion_path = src.motion.string();
  rec.audio_path = src.audio.string();
  PairReport rep;
  rep.name = src.name;
  rep.style = src.style;

  // 1. The motion, in its own time (frame k at k / fps).
  motion::MotionClip clip = read_pair_motion(src, o, rec, rep);
  rep.frames = clip.num_frames();

  // 2. The music and its beats (whole song, song time).
  if (!fs::is_regular_file(src.audio)) throw input_error(src.audio.string(), ": missing file");
  const audio::Audio song = audio::load_audio(src.audio);
  const audio::BeatResult beats = audio::track_beats(song);
  if (beats.beat_times_s.size() < 2) {
    throw input_error(src.audio.string(), ": no beats found (", beats.beat_times_s.size(), " beat)");
  }
  rec.tempo_bpm = beats.tempo_bpm;

  // 3. Time alignment: the kinematic beats against the music beats.
  const std::vector<double> velocity =
      kinetic_velocity(motion::joint_positions(motion::smpl_skeleton(), clip), clip.fps);
  const std::vector<double> kin = velocity_minima(velocity, clip.fps);
  const double duration = clip.duration_s();
  Alignment al;
  if (align_of(o)) {
    al = estimate_alignment(beats.beat_times_s, velocity, clip.fps, rec.nominal_start_s, o.alignment);
  } else {
    al.bc_before = al.bc_after = beat_consistency(beats.beat_times_s, kin, o.alignment.sigma_s,
                                                  rec.nominal_start_s, rec.nominal_start_s + duration);
  }
  rec.time_scale = al.scale;
  rec.time_offset_s = al.offset_s;
  rec.bc_before = al.bc_before;
  rec.bc_after = al.bc_after;
  rec.motion_start_s = rec.nominal_start_s + al.offset_s;
  clip.fps = clip.fps / al.scale;  // exact: frame k now sits at pair time k * scale / fps
  const double span = clip.duration_s();

  // 4. The beats the motion covers, pair time.
  const std::vector<double> song_beats = covered_beats(beats.beat_times_s, span, src, rec);

  // 5. Music features at those beats.
  const audio::MusicFeatures feats = audio::extract_features(song, song_beats);
  rec.per_beat = feats.per_beat;
  rec.per_segment = feats.per_segment;

  // 6. Key poses and fitted curves.
  curves::FitOptions fit = o.fit;
  fit.num_threads = 1;
  const curves::RawCurves raw = curves::fit_curves(clip, rec.beat_times_s, fit);
  rec.key_poses = raw.key_poses;
  rec.segments = raw.segments;
  const curves::ReconstructionError err = curves::curves_error(clip, curves::Curves(raw));
  rec.fit_rotation_mean_deg = err.rotation_mean_deg;
  rec.fit_fk_mean_mm = err.fk_mean_mm;
  rec.motion = std::move(clip);

  if (report) {
    rep.beats = static_cast<int>(rec.beat_times_s.size());
    rep.tempo_bpm = rec.tempo_bpm;
    rep.time_scale = al.scale;
    rep.time_offset_s = al.offset_s;
    rep.bc_before = al.bc_before;
    rep.bc_after = al.bc_after;
    rep.fit_rotation_mean_deg = rec.fit_rotation_mean_deg;
    rep.fit_fk_mean_mm = rec.fit_fk_mean_mm;
    rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    *report = rep;
  }
  return rec;
}

namespace {

// The header the output must carry: the format, the folders, the options, the split file's hash
// and a stamp of every input file.
DatasetHeader dataset_header(const PrepareOptions& o, const std::vector<PairSource>& pairs) {
  DatasetHeader header;
  header.format = std::string(source_format_name(o.format));
  header.source_dir = fs::absolute(o.source_dir).lexically_normal().string();
  header.options = options_string(o, align_of(o));
  if (o.split_file) {
    header.split_file = fs::absolute(*o.split_file).lexically_normal().string();
    const std::string bytes = read_file_text(*o.split_file);
    header.split_hash = fnv1a64(bytes.data(), bytes.size());
  }
  for (const auto& p : pairs) {
    if (o.format == SourceFormat::kDwm) {
      for (const char* f : {"skeletons.json", "config.json"}) header.inputs.push_back(stamp_of(p.motion / f));
    } else {
      header.inputs.push_back(stamp_of(p.motion));
    }
    header.inputs.push_back(stamp_of(p.audio));
  }
  std::sort(header.inputs.begin(), header.inputs.end(),
            [](const auto& a, const auto& b) { return a.path < b.path; });
  return header;
}

// Every pair prepared on o.num_threads threads: its record, or (an input error: the pair is
// skipped) no record and the error in errors[i]. Anything else (a bad option, a bug, out of
// memory) stops the whole run, rethrown once the workers are done.
struct PreparedPairs {
  std::vector<std::optional<PairRecord>> records;
  std::vector<PairReport> reports;
  std::vector<std::string> errors;
};

PreparedPairs prepare_all(const std::vector<PairSource>& pairs, const PrepareOptions& o) {
  PreparedPairs out;
  out.records.resize(pairs.size());
  out.reports.resize(pairs.size());
  out.errors.resize(pairs.size());
  std::vector<std::exception_ptr> failures(pairs.size());
  std::atomic<size_t> next{0};
  auto worker = [&]() {
    for (size_t i = next++; i < pairs.size(); i = next++) {
      try {
        out.records[i] = prepare_pair(pairs[i], o, &out.reports[i]);
      } catch (const Error& e) {
        if (e.kind() == ErrorKind::kInput)
          out.errors[i] = e.what();
        else
          failures[i] = std::current_exception();
      } catch (...) {
        failures[i] = std::current_exception();
      }
    }
  };
  const int nt = std::max(1, std::min<int>(o.num_threads, static_cast<int>(pairs.size())));
  std::vector<std::thread> threads;
  for (int t = 1; t < nt; ++t) threads.emplace_back(worker);
  worker();
  for (auto& t : threads) t.join();
  for (const auto& f : failures)
    if (f) std::rethrow_exception(f);
  return out;
}

}  // namespace

void PrepareOptions::validate() const {
  if (num_threads < 1) throw usage_error("prepare options: num_threads (--threads) must be at least 1 (got ", num_threads, ")");
  if (output.empty()) throw usage_error("prepare options: no output file given (output, -o FILE)");
  alignment.validate();
  fit.validate();
  retarget.validate();
}

PrepareSummary prepare_dataset(const PrepareOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  o.validate();
  PrepareSummary sum;
  std::vector<std::string> unpaired;
  const std::vector<PairSource> pairs = discover_pairs(o.format, o.source_dir, &unpaired);
  sum.found = static_cast<int>(pairs.size() + unpaired.size());
  for (const auto& u : unpaired) {
    log_warn("prepare: skipping ", u);
    sum.skipped.push_back({u.substr(0, u.find(": ")), u.substr(u.find(": ") + 2)});
  }

  // The header the output must carry.
  std::map<std::string, std::string> split;
  if (o.split_file) split = read_split_file(*o.split_file);
  const DatasetHeader header = dataset_header(o, pairs);

  // Is the cache up to date?
  if (!fs::exists(o.output)) {
    sum.cache_state = "missing";
  } else if (o.force) {
    sum.cache_state = "forced";
  } else {
    try {
      Dataset old = load_dataset(o.output);
      if (old.header == header) {
        sum.cache_state = "up to date";
        sum.kept = static_cast<int>(old.pairs.size());
        sum.rebuilt = false;
        sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        return sum;
      }
      sum.cache_state = "inputs changed";
    } catch (const Error& e) {
      sum.cache_state = std::string("corrupt: ") + e.what();
      log_warn("prepare: ", e.what(), "; rebuilding");
    }
  }

  // Prepare the pairs in parallel.
  PreparedPairs prepared = prepare_all(pairs, o);
  auto& records = prepared.records;
  auto& reports = prepared.reports;
  const auto& errors = prepared.errors;

  Dataset ds;
  ds.header = header;
  for (size_t i = 0; i < pairs.size(); ++i) {
    if (!records[i]) {
      log_warn("prepare: skipping pair ", pairs[i].name, ": ", errors[i]);
      sum.skipped.push_back({pairs[i].name, errors[i]});
      continue;
    }
    PairRecord& r = *records[i];
    if (o.split_file) {
      auto it = split.find(r.name);
      if (it != split.end()) r.split = it->second;
      else log_warn("prepare: pair ", r.name, " is not listed in ", o.split_file->string());
    }
    reports[i].split = r.split;
    sum.pairs.push_back(reports[i]);
    ds.pairs.push_back(std::move(r));
  }
  sum.kept = static_cast<int>(ds.pairs.size());
  if (ds.pairs.empty()) {
    throw input_error(o.source_dir.string(), ": no pair could be prepared (", sum.found,
                      " found, all skipped)");
  }
  save_dataset(o.output, ds);
  sum.rebuilt = true;
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  log_info("prepare: kept ", sum.kept, " of ", sum.found, " pairs in ", sum.seconds, " s");
  return sum;
}

}  // namespace df::data
