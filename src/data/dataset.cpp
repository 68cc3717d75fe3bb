#include "data/dataset.h"

#include <cstring>
#include <sstream>

#include "base/error.h"
#include "base/file.h"

namespace df::data {

namespace fs = std::filesystem;

// File layout (little-endian; docs/DATA.md):
//   magic[8] "DFDATA\r\n", u32 version, u64 payload_size, payload, u64 fnv1a64(payload)
//   payload = header, u64 pair count, pairs...
// Strings are u64 length + bytes; vectors are u64 count + elements; doubles are IEEE-754 f64.

std::uint64_t fnv1a64(const void* data, std::size_t size, std::uint64_t h) {
  // ref: FNV-1a, offset basis 14695981039346656037, prime 1099511628211.
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < size; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

bool PairRecord::operator==(const PairRecord& o) const {
  auto same_pose = [](const motion::Pose& a, const motion::Pose& b) {
    return a.root_translation_m == b.root_translation_m && a.local_rotations == b.local_rotations;
  };
  auto same_poses = [&](const std::vector<motion::Pose>& a, const std::vector<motion::Pose>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i) if (!same_pose(a[i], b[i])) return false;
    return true;
  };
  auto same_params = [](const curves::TcbParams& a, const curves::TcbParams& b) {
    return a.tension == b.tension && a.continuity == b.continuity && a.bias == b.bias &&
           a.u1 == b.u1 && a.d1 == b.d1 && a.u2 == b.u2 && a.d2 == b.d2;
  };
  if (segments.size() != o.segments.size()) return false;
  for (size_t i = 0; i < segments.size(); ++i) {
    for (int c = 0; c < curves::kNumCurves; ++c) if (!same_params(segments[i][c], o.segments[i][c])) return false;
  }
  return name == o.name && style == o.style && split == o.split && motion_path == o.motion_path &&
         audio_path == o.audio_path && nominal_start_s == o.nominal_start_s &&
         time_scale == o.time_scale && time_offset_s == o.time_offset_s &&
         motion_start_s == o.motion_start_s && bc_before == o.bc_before && bc_after == o.bc_after &&
         tempo_bpm == o.tempo_bpm && beat_times_s == o.beat_times_s && per_beat == o.per_beat &&
         per_segment == o.per_segment && same_poses(key_poses, o.key_poses) &&
         motion.fps == o.motion.fps && same_poses(motion.frames, o.motion.frames) &&
         fit_rotation_mean_deg == o.fit_rotation_mean_deg && fit_fk_mean_mm == o.fit_fk_mean_mm &&
         retarget_angle_deg == o.retarget_angle_deg && retarget_position_mm == o.retarget_position_mm;
}

namespace {

class Writer {
 public:
  template <typename T>
  void pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const char* p = reinterpret_cast<const char*>(&v);
    buf_.append(p, sizeof(T));
  }
  void u64(std::uint64_t v) { pod(v); }
  void f64(double v) { pod(v); }
  void str(const std::string& s) { u64(s.size()); buf_.append(s); }
  void pose(const motion::Pose& p) {
    f64(p.root_translation_m.x), f64(p.root_translation_m.y), f64(p.root_translation_m.z);
    for (const auto& q : p.local_rotations) f64(q.x), f64(q.y), f64(q.z), f64(q.w);
  }
  void poses(const std::vector<motion::Pose>& v) { u64(v.size()); for (const auto& p : v) pose(p); }
  void doubles(const std::vector<double>& v) { u64(v.size()); for (double d : v) f64(d); }
  void steps(const std::vector<audio::StepFeatures>& v) {
    u64(v.size());
    for (const auto& s : v) for (float f : s) pod(f);
  }
  std::string& bytes() { return buf_; }

 private:
  std::string buf_;
};

class Reader {
 public:
  Reader(const std::uint8_t* p, size_t n, std::string source) : p_(p), n_(n), src_(std::move(source)) {}
  template <typename T>
  T pod() {
    if (n_ - pos_ < sizeof(T)) throw input_error(src_, ": truncated dataset (at byte ", pos_, ")");
    T v;
    std::memcpy(&v, p_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::uint64_t u64() { return pod<std::uint64_t>(); }
  double f64() { return pod<double>(); }
  std::uint64_t count(size_t elem_bytes) {
    const std::uint64_t c = u64();
    if (elem_bytes > 0 && c > (n_ - pos_) / elem_bytes) {
      throw input_error(src_, ": truncated dataset (a count of ", c, " at byte ", pos_, ")");
    }
    return c;
  }
  std::string str() {
    const std::uint64_t len = count(1);
    std::string s(reinterpret_cast<const char*>(p_ + pos_), len);
    pos_ += len;
    return s;
  }
  motion::Pose pose() {
    motion::Pose p;
    p.root_translation_m.x = f64(), p.root_translation_m.y = f64(), p.root_translation_m.z = f64();
    for (auto& q : p.local_rotations) q.x = f64(), q.y = f64(), q.z = f64(), q.w = f64();
    return p;
  }
  std::vector<motion::Pose> poses() {
    std::vector<motion::Pose> v(count(8 * 99));
    for (auto& p : v) p = pose();
    return v;
  }
  std::vector<double> doubles() {
    std::vector<double> v(count(8));
    for (auto& d : v) d = f64();
    return v;
  }
  std::vector<audio::StepFeatures> steps() {
    std::vector<audio::StepFeatures> v(count(4 * audio::kStepFeatureDim));
    for (auto& s : v) for (float& f : s) f = pod<float>();
    return v;
  }
  bool done() const { return pos_ == n_; }

 private:
  const std::uint8_t* p_;
  size_t n_;
  size_t pos_ = 0;
  std::string src_;
};

void write_header(Writer& w, const DatasetHeader& h) {
  w.str(h.format);
  w.str(h.source_dir);
  w.str(h.options);
  w.str(h.split_file);
  w.u64(h.split_hash);
  w.u64(h.inputs.size());
  for (const auto& in : h.inputs) {
    w.str(in.path);
    w.u64(in.size_bytes);
    w.pod(in.mtime_ns);
  }
}

DatasetHeader read_header(Reader& r, std::uint32_t version) {
  DatasetHeader h;
  h.version = version;
  h.format = r.str();
  h.source_dir = r.str();
  h.options = r.str();
  h.split_file = r.str();
  h.split_hash = r.u64();
  h.inputs.resize(r.count(24));
  for (auto& in : h.inputs) {
    in.path = r.str();
    in.size_bytes = r.u64();
    in.mtime_ns = r.pod<std::int64_t>();
  }
  return h;
}

void write_pair(Writer& w, const PairRecord& p) {
  for (const std::string* s : {&p.name, &p.style, &p.split, &p.motion_path, &p.audio_path}) w.str(*s);
  for (double d : {p.nominal_start_s, p.time_scale, p.time_offset_s, p.motion_start_s, p.bc_before,
                   p.bc_after, p.tempo_bpm, p.fit_rotation_mean_deg, p.fit_fk_mean_mm,
                   p.retarget_angle_deg, p.retarget_position_mm}) {
    w.f64(d);
  }
  w.doubles(p.beat_times_s);
  w.steps(p.per_beat);
  w.steps(p.per_segment);
  w.poses(p.key_poses);
  w.u64(p.segments.size());
  for (const auto& seg : p.segments) {
    for (const auto& c : seg) {
      for (double d : {c.tension, c.continuity, c.bias, c.u1, c.d1, c.u2, c.d2}) w.f64(d);
    }
  }
  w.f64(p.motion.fps);
  w.poses(p.motion.frames);
}

PairRecord read_pair(Reader& r) {
  PairRecord p;
  for (std::string* s : {&p.name, &p.style, &p.split, &p.motion_path, &p.audio_path}) *s = r.str();
  for (double* d : {&p.nominal_start_s, &p.time_scale, &p.time_offset_s, &p.motion_start_s,
                    &p.bc_before, &p.bc_after, &p.tempo_bpm, &p.fit_rotation_mean_deg,
                    &p.fit_fk_mean_mm, &p.retarget_angle_deg, &p.retarget_position_mm}) {
    *d = r.f64();
  }
  p.beat_times_s = r.doubles();
  p.per_beat = r.steps();
  p.per_segment = r.steps();
  p.key_poses = r.poses();
  p.segments.resize(r.count(8 * 7 * curves::kNumCurves));
  for (auto& seg : p.segments) {
    for (auto& c : seg) {
      for (double* d : {&c.tension, &c.continuity, &c.bias, &c.u1, &c.d1, &c.u2, &c.d2}) *d = r.f64();
    }
  }
  p.motion.fps = r.f64();
  p.motion.frames = r.poses();
  return p;
}

struct Opened {
  std::vector<std::uint8_t> bytes;
  std::uint32_t version = 0;
  size_t payload_offset = 0, payload_size = 0;
};

Opened open_checked(const fs::path& path) {
  Opened o;
  o.bytes = read_file_bytes(path);
  const std::string src = path.string();
  const size_t fixed = sizeof(kDatasetMagic) + 4 + 8;
  if (o.bytes.size() < sizeof(kDatasetMagic) ||
      std::memcmp(o.bytes.data(), kDatasetMagic, sizeof(kDatasetMagic)) != 0) {
    throw input_error(src, ": not a danceformer dataset (bad magic)");
  }
  if (o.bytes.size() < fixed + 8) throw input_error(src, ": truncated dataset");
  std::memcpy(&o.version, o.bytes.data() + 8, 4);
  if (o.version != kDatasetVersion) {
    throw input_error(src, ": dataset version ", o.version, " is not supported (this build reads ",
                      kDatasetVersion, "); run `danceformer prepare` again");
  }
  std::uint64_t payload = 0;
  std::memcpy(&payload, o.bytes.data() + 12, 8);
  if (payload != o.bytes.size() - fixed - 8) {
    throw input_error(src, ": truncated or corrupt dataset (payload size ", payload, ", file holds ",
                      o.bytes.size() - fixed - 8, ")");
  }
  o.payload_offset = fixed;
  o.payload_size = payload;
  std::uint64_t stored = 0;
  std::memcpy(&stored, o.bytes.data() + fixed + payload, 8);
  if (fnv1a64(o.bytes.data() + fixed, payload) != stored) {
    throw input_error(src, ": corrupt dataset (checksum mismatch)");
  }
  return o;
}

}  // namespace

void save_dataset(const fs::path& path, const Dataset& ds) {
  Writer w;
  write_header(w, ds.header);
  w.u64(ds.pairs.size());
  for (const auto& p : ds.pairs) write_pair(w, p);
  const std::string& payload = w.bytes();
  std::string out;
  out.reserve(payload.size() + 28);
  out.append(kDatasetMagic, sizeof(kDatasetMagic));
  const std::uint32_t version = kDatasetVersion;
  out.append(reinterpret_cast<const char*>(&version), 4);
  const std::uint64_t size = payload.size();
  out.append(reinterpret_cast<const char*>(&size), 8);
  out.append(payload);
  const std::uint64_t sum = fnv1a64(payload.data(), payload.size());
  out.append(reinterpret_cast<const char*>(&sum), 8);
  write_file_atomic(path, out);
}

Dataset load_dataset(const fs::path& path) {
  const Opened o = open_checked(path);
  Reader r(o.bytes.data() + o.payload_offset, o.payload_size, path.string());
  Dataset ds;
  ds.header = read_header(r, o.version);
  ds.pairs.resize(r.count(64));
  for (auto& p : ds.pairs) p = read_pair(r);
  if (!r.done()) throw input_error(path.string(), ": corrupt dataset (trailing bytes)");
  return ds;
}

DatasetHeader load_dataset_header(const fs::path& path) {
  const Opened o = open_checked(path);
  Reader r(o.bytes.data() + o.payload_offset, o.payload_size, path.string());
  return read_header(r, o.version);
}

}  // namespace df::data
