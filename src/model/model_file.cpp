#include "model/model_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "base/file.h"
#include "model/formats.h"

namespace df::model {

static_assert(std::endian::native == std::endian::little, "the model file is little-endian");

namespace {

constexpr char kMagic[8] = {'D', 'F', 'M', 'O', 'D', 'E', 'L', '\x1a'};
constexpr std::size_t kFixedHeader = 24;  // magic + version + flags + header length
constexpr std::size_t kWeightsAlignment = 64;

template <typename T>
void put(std::vector<std::uint8_t>& out, T v) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
  out.insert(out.end(), p, p + sizeof(T));
}

template <typename T>
T get(std::span<const std::uint8_t> in, std::size_t at) {
  T v;
  std::memcpy(&v, in.data() + at, sizeof(T));
  return v;
}

std::string shape_text(const std::vector<std::int64_t>& s) {
  std::string r = "[";
  for (size_t i = 0; i < s.size(); ++i) r += (i ? ", " : "") + std::to_string(s[i]);
  return r + "]";
}

}  // namespace

std::vector<TensorSpec> net_tensor_specs(const NetConfig& cfg, const std::string& prefix) {
  return layout::tensors(layout::net(cfg), prefix);
}

std::vector<TensorSpec> discriminator_tensor_specs(const NetConfig& cfg, const std::string& prefix) {
  return layout::tensors(layout::discriminator(cfg), prefix);
}

std::vector<TensorSpec> model_tensor_specs(const ModelConfig& cfg, bool with_discriminators) {
  std::vector<TensorSpec> out = net_tensor_specs(cfg.stage1, "stage1.");
  auto append = [&](std::vector<TensorSpec> v) { out.insert(out.end(), v.begin(), v.end()); };
  if (cfg.has_stage2()) append(net_tensor_specs(cfg.stage2, "stage2."));
  if (with_discriminators) {
    append(discriminator_tensor_specs(cfg.stage1, "disc1."));
    if (cfg.has_stage2()) append(discriminator_tensor_specs(cfg.stage2, "disc2."));
  }
  return out;
}

std::int64_t parameter_count(const std::vector<TensorSpec>& specs) {
  std::int64_t n = 0;
  for (const auto& s : specs)
    if (!s.buffer) n += s.numel();
  return n;
}

const NamedTensor* ModelFile::find(const std::string& name) const {
  for (const auto& t : tensors)
    if (t.name == name) return &t;
  return nullptr;
}

namespace {

// Branch-free over the bits (a float is inf or NaN when its exponent bits are all ones), so the
// loop vectorises: the check runs over every weight of a model at each load.
bool all_finite(std::span<const float> values) {
  bool bad = false;
  for (float v : values) bad |= (std::bit_cast<std::uint32_t>(v) & 0x7f800000u) == 0x7f800000u;
  return !bad;
}

// Throws unless `tensors` are exactly the config's model_tensor_specs (names and shapes, any
// order) with finite values.
void validate_tensors(const ModelConfig& config, bool discriminators, const std::vector<TensorView>& tensors,
                      const std::string& what) {
  config.validate(what);
  const std::vector<TensorSpec> specs = model_tensor_specs(config, discriminators);
  std::map<std::string_view, const TensorView*> by_name;
  for (const auto& t : tensors) {
    if (!by_name.emplace(t.name, &t).second)
      throw model_error(what, ": corrupted header (tensor ", t.name, " twice)");
  }
  for (const auto& s : specs) {
    auto it = by_name.find(s.name);
    if (it == by_name.end())
      throw model_error(what, ": mismatched weights: tensor ", s.name, " of the config's network is missing");
    if (it->second->shape != s.shape)
      throw model_error(what, ": mismatched weights: tensor ", s.name, " has shape ", shape_text(it->second->shape),
                        ", the config's network needs ", shape_text(s.shape));
    if (static_cast<std::int64_t>(it->second->values.size()) != s.numel())
      throw internal_error(what, ": tensor ", s.name, " holds ", it->second->values.size(), " values for shape ",
                           shape_text(s.shape));
    if (!all_finite(it->second->values)) throw model_error(what, ": tensor ", s.name, " holds a non-finite value");
  }
  if (by_name.size() != specs.size()) {
    std::map<std::string_view, bool> known;
    for (const auto& s : specs) known[s.name] = true;
    for (const auto& t : tensors)
      if (!known.count(t.name))
        throw model_error(what, ": mismatched weights: tensor ", t.name, " is not in the config's network");
  }
}

// A file mapped read-only; unmapped with the last view of it.
struct Mapping {
  void* data = nullptr;
  std::size_t size = 0;
  Mapping(const Mapping&) = delete;
  Mapping& operator=(const Mapping&) = delete;
  Mapping(void* d, std::size_t n) : data(d), size(n) {}
  ~Mapping() { ::munmap(data, size); }
};

struct Fd {
  int fd;
  ~Fd() { ::close(fd); }
};

}  // namespace

void ModelFile::validate(const std::string& what) const { ModelView::of(*this, what); }

void ModelView::index() {
  by_name_.clear();
  by_name_.reserve(tensors.size());
  for (std::size_t i = 0; i < tensors.size(); ++i) by_name_.emplace_back(tensors[i].name, i);
  std::sort(by_name_.begin(), by_name_.end());
}

const TensorView* ModelView::find(const std::string& name) const {
  auto it = std::lower_bound(by_name_.begin(), by_name_.end(), std::string_view(name),
                             [](const auto& e, std::string_view n) { return e.first < n; });
  return it != by_name_.end() && it->first == name ? &tensors[it->second] : nullptr;
}

ModelView ModelView::of_unchecked(const ModelFile& file) {
  ModelView v;
  v.config = file.config;
  v.discriminators = file.discriminators;
  v.tensors.reserve(file.tensors.size());
  for (const auto& t : file.tensors) v.tensors.push_back({t.name, t.shape, t.values});
  v.index();
  return v;
}

ModelView ModelView::of(const ModelFile& file, const std::string& source) {
  ModelView v = of_unchecked(file);
  validate_tensors(v.config, v.discriminators, v.tensors, source);
  return v;
}

ModelFile ModelView::to_model_file() const {
  ModelFile m;
  m.config = config;
  m.discriminators = discriminators;
  m.tensors.reserve(tensors.size());
  for (const auto& t : tensors) m.tensors.push_back({t.name, t.shape, {t.values.begin(), t.values.end()}});
  return m;
}

std::vector<std::uint8_t> model_file_to_bytes(const ModelFile& m) {
  nlohmann::json tensors = nlohmann::json::array();
  for (const auto& t : m.tensors) tensors.push_back({{"name", t.name}, {"shape", t.shape}});
  nlohmann::json header{{"config", nlohmann::json::parse(to_json_text(m.config))}, {"tensors", tensors}};
  std::string h = header.dump();
  // Spaces after the JSON (still valid JSON) so that the weights start 64-byte aligned and a
  // mapped file's tensors can be used in place.
  h.append((kWeightsAlignment - (kFixedHeader + h.size()) % kWeightsAlignment) % kWeightsAlignment, ' ');
  std::vector<std::uint8_t> out(kMagic, kMagic + 8);
  put<std::uint32_t>(out, kModelFileVersion);
  put<std::uint32_t>(out, m.discriminators ? 1u : 0u);
  put<std::uint64_t>(out, h.size());
  out.insert(out.end(), h.begin(), h.end());
  for (const auto& t : m.tensors) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(t.values.data());
    out.insert(out.end(), p, p + t.values.size() * sizeof(float));
  }
  put<std::uint32_t>(out, crc32(out.data(), out.size()));
  return out;
}

namespace {

// The fixed part: magic, version, flags and the header's length, checked against the file's size.
struct FixedHeader {
  std::uint32_t flags = 0;
  std::uint64_t header_bytes = 0;
};
FixedHeader check_fixed_header(std::span<const std::uint8_t> in, const std::string& source) {
  const std::size_t size = in.size();
  if (size < kFixedHeader + 4)
    throw model_error(source, ": truncated or not a model file (", size, " bytes; a model file has at least ",
                      kFixedHeader + 4, ")");
  if (std::memcmp(in.data(), kMagic, 8) != 0)
    throw model_error(source, ": not a danceformer model file (wrong magic bytes)");
  const auto version = get<std::uint32_t>(in, 8);
  if (version != kModelFileVersion)
    throw model_error(source, ": model file version ", version, " is not supported (this build reads version ",
                      kModelFileVersion, ")");
  FixedHeader h{get<std::uint32_t>(in, 12), get<std::uint64_t>(in, 16)};
  if (h.flags > 1u) throw model_error(source, ": unknown flags ", h.flags, " (this build knows bit 0 only)");
  if (h.header_bytes > size - kFixedHeader - 4)
    throw model_error(source, ": truncated (header of ", h.header_bytes, " bytes in a file of ", size, ")");
  return h;
}

// The JSON header: an object with "config" and a "tensors" list.
nlohmann::json parse_header_json(std::span<const std::uint8_t> in, std::uint64_t hlen, const std::string& source) {
  nlohmann::json header;
  try {
    // Nesting is limited: the config is serialised again (recursively) below, and a header of
    // [[[[... 60 000 deep would overflow the stack there.
    constexpr int kMaxDepth = 64;
    const nlohmann::json::parser_callback_t depth_guard = [&](int depth, nlohmann::json::parse_event_t,
                                                              nlohmann::json&) {
      if (depth > kMaxDepth) throw model_error(source, ": corrupted header (nested deeper than ", kMaxDepth, ")");
      return true;
    };
    header = nlohmann::json::parse(in.begin() + kFixedHeader,
                                   in.begin() + kFixedHeader + static_cast<std::ptrdiff_t>(hlen), depth_guard);
  } catch (const nlohmann::json::exception& e) {
    throw model_error(source, ": corrupted header (", e.what(), ")");
  }
  if (!header.is_object() || !header.contains("config") || !header.contains("tensors") ||
      !header["tensors"].is_array())
    throw model_error(source, ": corrupted header (no config or tensor list)");
  return header;
}

// One tensor of the list: its name, shape, byte offset in the file and number of floats.
struct TensorEntry {
  std::string name;
  std::vector<std::int64_t> shape;
  std::size_t offset;
  std::int64_t count;
};

// The tensor list, laid out from `offset` on; each shape checked against the file's `size`.
// `offset` ends past the last tensor.
std::vector<TensorEntry> tensor_entries(const nlohmann::json& list, std::size_t& offset, std::size_t size,
                                        const std::string& source) {
  std::vector<TensorEntry> entries;
  try {
    for (const auto& t : list) {
      const auto& shape = t.at("shape");
      if (!shape.is_array()) throw model_error(source, ": corrupted header (a tensor shape is not a list)");
      for (const auto& v : shape)
        if (!v.is_number_integer()) throw model_error(source, ": corrupted header (a tensor shape entry is not an integer)");
      TensorEntry e{t.at("name").get<std::string>(), shape.get<std::vector<std::int64_t>>(), offset, 1};
      for (std::int64_t s : e.shape) {
        if (s < 0 || s > static_cast<std::int64_t>(size)) throw model_error(source, ": corrupted header (bad tensor shape)");
        e.count *= s;
        if (e.count > static_cast<std::int64_t>(size)) throw model_error(source, ": truncated (tensor larger than the file)");
      }
      offset += static_cast<std::size_t>(e.count) * sizeof(float);
      if (offset > size) throw model_error(source, ": truncated (the header describes more weights than the file holds)");
      entries.push_back(std::move(e));
    }
  } catch (const nlohmann::json::exception& e) {
    throw model_error(source, ": corrupted header (", e.what(), ")");
  }
  return entries;
}

}  // namespace

ModelView ModelView::parse(std::span<const std::uint8_t> in, const std::string& source) {
  const std::size_t size = in.size();
  const FixedHeader fixed = check_fixed_header(in, source);
  const auto flags = fixed.flags;
  const auto hlen = fixed.header_bytes;
  const nlohmann::json header = parse_header_json(in, hlen, source);
  std::size_t offset = kFixedHeader + hlen;
  const std::vector<TensorEntry> entries = tensor_entries(header["tensors"], offset, size, source);
  const std::size_t expected = offset + 4;
  if (size < expected)
    throw model_error(source, ": truncated (", size, " bytes, the header describes ", expected, ")");
  if (size > expected)
    throw model_error(source, ": ", size - expected, " unexpected bytes after the weights");
  const auto stored_crc = get<std::uint32_t>(in, size - 4);
  if (crc32(in.data(), size - 4) != stored_crc)
    throw model_error(source, ": checksum mismatch (the file is corrupted)");
  ModelView m;
  m.config = model_config_from_json_text(header["config"].dump(), source);
  m.config.validate(source);
  m.discriminators = (flags & 1u) != 0;
  // The config alone fixes every tensor's shape (model_tensor_specs). A file whose weights are
  // not exactly those is refused here, so the sizes a config names are never allocated beyond
  // what the file itself holds (docs/HARDENING.md F3).
  {
    const auto specs = model_tensor_specs(m.config, m.discriminators);
    std::int64_t need = 0;
    for (const auto& s : specs) need += s.numel();
    const auto held = static_cast<std::int64_t>((offset - (kFixedHeader + hlen)) / sizeof(float));
    if (need != held)
      throw model_error(source, ": mismatched weights: the config's networks have ", need,
                        " weights, the file holds ", held);
  }
  // Views of the bytes. The weights are float32; a writer pads the header so that they start
  // 64-byte aligned (model_file_to_bytes). Files whose header is not padded have them at any
  // offset: those are copied once into an aligned buffer.
  const std::uint8_t* weights = in.data() + kFixedHeader + hlen;
  std::size_t base = kFixedHeader + hlen;
  if (reinterpret_cast<std::uintptr_t>(weights) % alignof(float) != 0) {
    auto copy = std::make_shared<std::vector<float>>((offset - base) / sizeof(float));
    std::memcpy(copy->data(), weights, offset - base);
    weights = reinterpret_cast<const std::uint8_t*>(copy->data());
    m.storage_ = std::move(copy);
  }
  m.tensors.reserve(entries.size());
  for (const auto& e : entries) {
    const auto* p = reinterpret_cast<const float*>(weights + (e.offset - base));
    m.tensors.push_back({e.name, e.shape, std::span<const float>(p, static_cast<std::size_t>(e.count))});
  }
  validate_tensors(m.config, m.discriminators, m.tensors, source);
  m.index();
  return m;
}

ModelView ModelView::open(const std::filesystem::path& path) {
  const std::string source = path.string();
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) throw model_error(source, ": file not found");
  if (std::filesystem::is_directory(status)) throw model_error(source, ": is a directory, not a file");
  const Fd fd{::open(path.c_str(), O_RDONLY | O_CLOEXEC)};
  struct stat st {};
  if (fd.fd < 0 || ::fstat(fd.fd, &st) != 0) throw model_error(source, ": cannot open for reading");
  const auto size = static_cast<std::size_t>(st.st_size);
  if (size < kFixedHeader + 4) {  // shorter than any model file: refused with parse's message
    const auto bytes = read_file_bytes(path);
    parse(bytes, source);
    throw internal_error(source, ": a ", size, "-byte file was accepted");
  }
  // MAP_POPULATE: one fault-in of the whole file instead of one page fault per 4 KiB.
  void* p = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd.fd, 0);
  if (p == MAP_FAILED) throw model_error(source, ": cannot map for reading (", std::strerror(errno), ")");
  auto mapping = std::make_shared<const Mapping>(p, size);
  ModelView v = parse({static_cast<const std::uint8_t*>(p), size}, source);
  if (!v.storage_) {  // else the views are of an aligned copy
    v.storage_ = std::move(mapping);
    v.mapped_ = true;
  }
  return v;
}

void release_mapped_pages(std::span<const float> values) {
  if (values.empty()) return;
  const auto page = static_cast<std::uintptr_t>(::sysconf(_SC_PAGESIZE));
  const auto a = reinterpret_cast<std::uintptr_t>(values.data()), b = a + values.size_bytes();
  const std::uintptr_t first = (a + page - 1) / page * page, end = b / page * page;
  // Advice on a read-only private file mapping: the pages come back from the file if touched.
  if (end > first) ::madvise(reinterpret_cast<void*>(first), end - first, MADV_DONTNEED);
}

ModelFile model_file_from_bytes(std::span<const std::uint8_t> in, const std::string& source) {
  return ModelView::parse(in, source).to_model_file();
}

ModelFile read_model_file(const std::filesystem::path& path) { return ModelView::open(path).to_model_file(); }

void write_model_file(const std::filesystem::path& path, const ModelFile& m) {
  const auto bytes = model_file_to_bytes(m);
  write_file_atomic(path, std::string(bytes.begin(), bytes.end()));
}

ModelFile random_model_file(const ModelConfig& config, bool with_discriminators, std::uint64_t seed) {
  config.validate();
  ModelFile m;
  m.config = config;
  m.discriminators = with_discriminators;
  // ref: splitmix64 (Steele, Lea, Flood 2014) for uniform draws.
  std::uint64_t state = seed;
  auto uniform01 = [&state]() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * (1.0 / 9007199254740992.0);
  };
  const std::vector<float> adjacency = skeleton_adjacency();
  for (const auto& s : model_tensor_specs(config, with_discriminators)) {
    NamedTensor t{s.name, s.shape, std::vector<float>(static_cast<std::size_t>(s.numel()))};
    switch (s.init) {
      case TensorSpec::Init::kUniform:
        for (auto& v : t.values) v = static_cast<float>((2 * uniform01() - 1) * s.bound);
        break;
      case TensorSpec::Init::kOnes:
        std::fill(t.values.begin(), t.values.end(), 1.0f);
        break;
      case TensorSpec::Init::kZeros:
        break;
      case TensorSpec::Init::kAdjacency:
        t.values = adjacency;
        break;
    }
    m.tensors.push_back(std::move(t));
  }
  return m;
}

}  // namespace df::model
