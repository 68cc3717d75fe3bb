// AIST++ motion .pkl (google/aistplusplus_api loader.py, ../shared/docs/SPECS.md §6.3): a pickled dict with
// smpl_poses (N, 72) axis-angle radians (global orient + 23 body joints), smpl_trans (N, 3),
// smpl_scaling (1,), 60 fps. A small, safe reader of Python's pickle protocols 2-5: only the
// opcodes and the few globals that numpy arrays, numbers, strings, lists, tuples and dicts
// need; anything else (arbitrary classes, code) is refused, and every length is bounds-checked.
#include <algorithm>
#include <bit>
#include <cstring>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "base/error.h"
#include "base/file.h"
#include "io/formats.h"

namespace df::io {

namespace {

enum class Kind { kNone, kBool, kInt, kFloat, kStr, kBytes, kTuple, kList, kDict, kGlobal, kDtype,
                  kArray, kScalar };

struct Obj;
using Ref = std::shared_ptr<Obj>;

struct Obj {
  Kind kind = Kind::kNone;
  long long i = 0;
  double f = 0;
  std::string s;               // str (UTF-8), bytes, or "module.name" of a global
  std::vector<Ref> items;      // tuple / list
  std::vector<std::pair<Ref, Ref>> dict;
  // dtype
  char type_char = 0;          // 'f', 'i', 'u', 'b'
  int itemsize = 0;
  bool big_endian = false;
  // array / scalar
  std::vector<long long> shape;
  Ref dtype;
  bool fortran = false;
  std::string data;
  bool built = false;
};

Ref make(Kind k) { auto o = std::make_shared<Obj>(); o->kind = k; return o; }

const char* kind_name(Kind k) {
  switch (k) {
    case Kind::kNone: return "None"; case Kind::kBool: return "bool"; case Kind::kInt: return "int";
    case Kind::kFloat: return "float"; case Kind::kStr: return "str"; case Kind::kBytes: return "bytes";
    case Kind::kTuple: return "tuple"; case Kind::kList: return "list"; case Kind::kDict: return "dict";
    case Kind::kGlobal: return "global"; case Kind::kDtype: return "numpy dtype";
    case Kind::kArray: return "numpy array"; case Kind::kScalar: return "numpy scalar";
  }
  return "?";
}

class Unpickler {
 public:
  Unpickler(std::span<const std::uint8_t> b, const std::string& src) : b_(b), src_(src) {}

  Ref run() {
    if (b_.size() < 2 || b_[0] != 0x80) {
      fail("not a Python pickle of protocol 2 or newer (AIST++ motion files are)");
    }
    for (size_t ops = 0;; ++ops) {
      if (ops > 50'000'000) fail("too many pickle operations");
      const std::uint8_t op = u8();
      switch (op) {
        case 0x80: {  // PROTO
          const int proto = u8();
          if (proto < 2 || proto > 5) fail("unsupported pickle protocol " + std::to_string(proto));
          break;
        }
        case 0x95: skip(8); break;  // FRAME (length is only a hint)
        case '.': {                 // STOP
          if (stack_.size() != 1) fail("malformed pickle (stack not balanced at STOP)");
          return stack_.back();
        }
        case '(': marks_.push_back(stack_.size()); break;            // MARK
        case '}': push(make(Kind::kDict)); break;                    // EMPTY_DICT
        case ']': push(make(Kind::kList)); break;                    // EMPTY_LIST
        case ')': push(make(Kind::kTuple)); break;                   // EMPTY_TUPLE
        case 'N': push(make(Kind::kNone)); break;                    // NONE
        case 0x88: case 0x89: {                                      // NEWTRUE / NEWFALSE
          auto o = make(Kind::kBool); o->i = op == 0x88; push(o); break;
        }
        case 'J': push_int(static_cast<std::int32_t>(le(4))); break;  // BININT
        case 'K': push_int(u8()); break;                             // BININT1
        case 'M': push_int(static_cast<long long>(le(2))); break;    // BININT2
        case 0x8a: {                                                 // LONG1
          const int n = u8();
          if (n > 8) fail("integer too large");
          std::uint64_t v = le(n);
          if (n > 0 && n < 8 && (v >> (8 * n - 1)) & 1) v |= ~0ull << (8 * n);  // sign-extend
          push_int(static_cast<long long>(v));
          break;
        }
        case 'G': {  // BINFLOAT, big-endian double
          const std::uint64_t v = be(8);
          auto o = make(Kind::kFloat); o->f = std::bit_cast<double>(v); push(o); break;
        }
        case 'X': push_str(Kind::kStr, le(4)); break;     // BINUNICODE
        case 0x8c: push_str(Kind::kStr, u8()); break;     // SHORT_BINUNICODE
        case 0x8d: push_str(Kind::kStr, le(8)); break;    // BINUNICODE8
        case 'B': push_str(Kind::kBytes, le(4)); break;   // BINBYTES
        case 'C': push_str(Kind::kBytes, u8()); break;    // SHORT_BINBYTES
        case 0x8e: push_str(Kind::kBytes, le(8)); break;  // BINBYTES8
        case 0x96: push_str(Kind::kBytes, le(8)); break;  // BYTEARRAY8 (protocol 5 in-band)
        case 'T': push_str(Kind::kBytes, le(4)); break;   // BINSTRING (Python 2 str)
        case 'U': push_str(Kind::kBytes, u8()); break;    // SHORT_BINSTRING
        case 'q': memo(u8()); break;                      // BINPUT
        case 'r': memo(le(4)); break;                     // LONG_BINPUT
        case 0x94: memo(memo_.size()); break;             // MEMOIZE
        case 'h': get(u8()); break;                       // BINGET
        case 'j': get(le(4)); break;                      // LONG_BINGET
        case 0x85: tuple_of(1); break;                    // TUPLE1
        case 0x86: tuple_of(2); break;                    // TUPLE2
        case 0x87: tuple_of(3); break;                    // TUPLE3
        case 't': {                                       // TUPLE
          auto items = pop_mark();
          auto o = make(Kind::kTuple); o->items = std::move(items); push(o); break;
        }
        case 'l': {                                       // LIST
          auto items = pop_mark();
          auto o = make(Kind::kList); o->items = std::move(items); push(o); break;
        }
        case 'a': {                                       // APPEND
          Ref v = pop();
          Ref l = top();
          if (l->kind != Kind::kList) fail("APPEND to a non-list");
          l->items.push_back(v);
          break;
        }
        case 'e': {                                       // APPENDS
          auto items = pop_mark();
          Ref l = top();
          if (l->kind != Kind::kList) fail("APPENDS to a non-list");
          l->items.insert(l->items.end(), items.begin(), items.end());
          break;
        }
        case 's': {                                       // SETITEM
          Ref v = pop(); Ref k = pop(); Ref d = top();
          if (d->kind != Kind::kDict) fail("SETITEM on a non-dict");
          d->dict.emplace_back(k, v);
          break;
        }
        case 'u': {                                       // SETITEMS
          auto items = pop_mark();
          Ref d = top();
          if (d->kind != Kind::kDict || items.size() % 2) fail("malformed SETITEMS");
          for (size_t i = 0; i < items.size(); i += 2) d->dict.emplace_back(items[i], items[i + 1]);
          break;
        }
        case 'c': {                                       // GLOBAL "module\nname\n"
          std::string mod = line(), name = line();
          push_global(mod, name);
          break;
        }
        case 0x93: {                                      // STACK_GLOBAL
          Ref name = pop(), mod = pop();
          if (name->kind != Kind::kStr || mod->kind != Kind::kStr) fail("malformed STACK_GLOBAL");
          push_global(mod->s, name->s);
          break;
        }
        case 'R': {                                       // REDUCE
          Ref args = pop(), fn = pop();
          push(reduce(fn, args));
          break;
        }
        case 'b': {                                       // BUILD
          Ref state = pop();
          build(top(), state);
          break;
        }
        default: {
          char buf[8];
          std::snprintf(buf, sizeof buf, "0x%02x", op);
          fail(std::string("unsupported pickle opcode ") + buf +
               " (only plain data and numpy arrays are read)");
        }
      }
    }
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw input_error(src_, ": ", what, " (at byte ", pos_, ")");
  }
  std::uint8_t u8() {
    if (pos_ >= b_.size()) fail("truncated pickle");
    return b_[pos_++];
  }
  void need(std::uint64_t n) const {
    if (n > b_.size() - pos_) fail("truncated pickle (a field runs past the end of the file)");
  }
  void skip(std::uint64_t n) { need(n); pos_ += n; }
  std::uint64_t le(int n) {
    need(n);
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(b_[pos_ + i]) << (8 * i);
    pos_ += n;
    return v;
  }
  std::uint64_t be(int n) {
    need(n);
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v = (v << 8) | b_[pos_ + i];
    pos_ += n;
    return v;
  }
  std::string line() {
    std::string s;
    while (true) {
      const char c = static_cast<char>(u8());
      if (c == '\n') return s;
      if (s.size() > 256) fail("malformed GLOBAL");
      s += c;
    }
  }
  void push(Ref o) {
    if (stack_.size() > 1'000'000) fail("pickle stack too deep");
    stack_.push_back(std::move(o));
  }
  void push_int(long long v) { auto o = make(Kind::kInt); o->i = v; push(o); }
  void push_str(Kind k, std::uint64_t n) {
    need(n);
    auto o = make(k);
    o->s.assign(reinterpret_cast<const char*>(b_.data() + pos_), n);
    pos_ += n;
    push(o);
  }
  Ref pop() {
    if (stack_.empty() || (!marks_.empty() && stack_.size() <= marks_.back())) fail("malformed pickle (stack underflow)");
    Ref o = stack_.back();
    stack_.pop_back();
    return o;
  }
  Ref top() {
    if (stack_.empty()) fail("malformed pickle (stack underflow)");
    return stack_.back();
  }
  std::vector<Ref> pop_mark() {
    if (marks_.empty()) fail("malformed pickle (no MARK)");
    const size_t m = marks_.back();
    marks_.pop_back();
    if (m > stack_.size()) fail("malformed pickle (MARK)");
    std::vector<Ref> items(stack_.begin() + m, stack_.end());
    stack_.resize(m);
    return items;
  }
  void tuple_of(int n) {
    std::vector<Ref> items(n);
    for (int i = n - 1; i >= 0; --i) items[i] = pop();
    auto o = make(Kind::kTuple); o->items = std::move(items); push(o);
  }
  void memo(std::uint64_t idx) {
    if (idx > 10'000'000) fail("memo index too large");
    memo_[idx] = top();
  }
  void get(std::uint64_t idx) {
    auto it = memo_.find(idx);
    if (it == memo_.end()) fail("malformed pickle (unknown memo entry)");
    push(it->second);
  }
  void push_global(const std::string& mod, const std::string& name) {
    static const char* kAllowed[] = {
        "numpy.core.multiarray._reconstruct", "numpy._core.multiarray._reconstruct",
        "numpy.ndarray", "numpy.dtype", "numpy.core.multiarray.scalar",
        "numpy._core.multiarray.scalar", "numpy.core.numeric._frombuffer",
        "numpy._core.numeric._frombuffer", "_codecs.encode"};
    const std::string full = mod + "." + name;
    if (std::find(std::begin(kAllowed), std::end(kAllowed), full) == std::end(kAllowed)) {
      fail("refusing Python object " + full + " (only numpy arrays and plain data are read)");
    }
    auto o = make(Kind::kGlobal);
    o->s = full;
    push(o);
  }
  static bool ends_with(const std::string& s, const char* suffix) {
    const size_t n = std::strlen(suffix);
    return s.size() >= n && s.compare(s.size() - n, n, suffix) == 0;
  }
  Ref arg(const Ref& args, size_t i) {
    if (args->kind != Kind::kTuple || i >= args->items.size()) fail("malformed arguments of a numpy object");
    return args->items[i];
  }
  Ref parse_dtype(const std::string& code) {
    // "f8", "<f4", "i8", "u1", "b1", ...
    auto o = make(Kind::kDtype);
    std::string c = code;
    if (!c.empty() && (c[0] == '<' || c[0] == '>' || c[0] == '|' || c[0] == '=')) {
      o->big_endian = c[0] == '>';
      c = c.substr(1);
    }
    if (c.size() < 2 || std::string("fiub").find(c[0]) == std::string::npos) {
      fail("unsupported numpy dtype \"" + code + "\" (numbers only)");
    }
    o->type_char = c[0];
    try { o->itemsize = std::stoi(c.substr(1)); } catch (...) { fail("bad numpy dtype \"" + code + "\""); }
    const int sz = o->itemsize;
    if (!(sz == 1 || sz == 2 || sz == 4 || sz == 8) || (o->type_char == 'f' && sz < 4)) {
      fail("unsupported numpy dtype \"" + code + "\"");
    }
    return o;
  }
  Ref reduce(const Ref& fn, const Ref& args) {
    if (fn->kind != Kind::kGlobal) fail("REDUCE of a non-callable");
    const std::string& f = fn->s;
    if (ends_with(f, "._reconstruct")) {
      return make(Kind::kArray);  // filled by BUILD
    }
    if (f == "numpy.dtype") {
      Ref code = arg(args, 0);
      if (code->kind != Kind::kStr && code->kind != Kind::kBytes) fail("malformed numpy dtype");
      return parse_dtype(code->s);
    }
    if (ends_with(f, ".scalar")) {
      Ref dt = arg(args, 0), data = arg(args, 1);
      if (dt->kind != Kind::kDtype || data->kind != Kind::kBytes) fail("malformed numpy scalar");
      if (data->s.size() != static_cast<size_t>(dt->itemsize)) fail("numpy scalar of the wrong size");
      auto o = make(Kind::kScalar); o->dtype = dt; o->data = data->s; o->built = true;
      return o;
    }
    if (ends_with(f, "._frombuffer")) {  // protocol 5: (buffer, dtype, shape, order)
      Ref buf = arg(args, 0), dt = arg(args, 1), shape = arg(args, 2), order = arg(args, 3);
      if (buf->kind != Kind::kBytes || dt->kind != Kind::kDtype || shape->kind != Kind::kTuple) {
        fail("malformed numpy buffer");
      }
      auto o = make(Kind::kArray);
      o->dtype = dt;
      o->data = buf->s;
      o->fortran = order->kind == Kind::kStr && order->s == "F";
      set_shape(o, shape);
      return o;
    }
    if (f == "_codecs.encode") {  // protocol 2 bytes: encode(latin-1 text, "latin1")
      Ref text = arg(args, 0);
      if (text->kind != Kind::kStr) fail("malformed bytes");
      auto o = make(Kind::kBytes);
      const std::string& u = text->s;  // UTF-8 of code points < 256
      for (size_t i = 0; i < u.size(); ++i) {
        const auto c = static_cast<unsigned char>(u[i]);
        if (c < 0x80) {
          o->s += static_cast<char>(c);
        } else if ((c == 0xc2 || c == 0xc3) && i + 1 < u.size()) {
          o->s += static_cast<char>(((c & 0x03) << 6) | (static_cast<unsigned char>(u[++i]) & 0x3f));
        } else {
          fail("malformed latin-1 bytes");
        }
      }
      return o;
    }
    fail("refusing to call " + f);
  }
  void set_shape(const Ref& a, const Ref& shape) {
    a->shape.clear();
    unsigned long long count = 1;
    for (const auto& d : shape->items) {
      if (d->kind != Kind::kInt || d->i < 0) fail("malformed numpy shape");
      a->shape.push_back(d->i);
      if (d->i != 0 && count > (1ull << 40) / static_cast<unsigned long long>(d->i)) fail("numpy array too large");
      count *= static_cast<unsigned long long>(d->i);
    }
    if (a->dtype->itemsize == 0 || a->data.size() != count * a->dtype->itemsize) {
      fail("numpy array data has " + std::to_string(a->data.size()) + " bytes, its shape needs " +
           std::to_string(count * a->dtype->itemsize));
    }
    a->built = true;
  }
  void build(const Ref& obj, const Ref& state) {
    if (obj->kind == Kind::kDtype) {
      // (version, endian, subarray, names, fields, elsize, alignment, flags)
      if (state->kind == Kind::kTuple && state->items.size() >= 2 && state->items[1]->kind == Kind::kStr) {
        const std::string& e = state->items[1]->s;
        if (e == ">") obj->big_endian = true;
        else if (e == "<" || e == "|" || e == "=") obj->big_endian = false;
        else fail("bad numpy byte order");
        if (state->items.size() >= 4 && state->items[3]->kind != Kind::kNone) fail("structured numpy dtypes are not supported");
      }
      return;
    }
    if (obj->kind == Kind::kArray && !obj->built) {
      // (version, shape, dtype, is_fortran, data) or without the version
      if (state->kind != Kind::kTuple || state->items.size() < 4) fail("malformed numpy array state");
      const size_t o = state->items.size() == 5 ? 1 : 0;
      Ref shape = state->items[o], dt = state->items[o + 1], fort = state->items[o + 2],
          data = state->items[o + 3];
      if (shape->kind != Kind::kTuple || dt->kind != Kind::kDtype) fail("malformed numpy array state");
      if (data->kind != Kind::kBytes) fail("numpy array of Python objects is not supported");
      obj->dtype = dt;
      obj->fortran = (fort->kind == Kind::kBool || fort->kind == Kind::kInt) && fort->i != 0;
      obj->data = data->s;
      set_shape(obj, shape);
      return;
    }
    fail(std::string("BUILD on a ") + kind_name(obj->kind));
  }

  std::span<const std::uint8_t> b_;
  std::string src_;
  size_t pos_ = 0;
  std::vector<Ref> stack_;
  std::vector<size_t> marks_;
  std::map<std::uint64_t, Ref> memo_;
};

// Element i (row-major / C order) of a numeric array or scalar, as double.
double element(const Obj& a, size_t flat) {
  const Obj& dt = *a.dtype;
  const size_t n = dt.itemsize;
  std::uint64_t raw = 0;
  unsigned char buf[8];
  std::memcpy(buf, a.data.data() + flat * n, n);
  for (size_t i = 0; i < n; ++i) {
    const size_t src = dt.big_endian ? n - 1 - i : i;
    raw |= static_cast<std::uint64_t>(buf[src]) << (8 * i);
  }
  switch (dt.type_char) {
    case 'f':
      return n == 4 ? static_cast<double>(std::bit_cast<float>(static_cast<std::uint32_t>(raw)))
                    : std::bit_cast<double>(raw);
    case 'i': {
      if (n < 8 && (raw >> (8 * n - 1)) & 1) raw |= ~0ull << (8 * n);
      return static_cast<double>(static_cast<std::int64_t>(raw));
    }
    default: return static_cast<double>(raw);
  }
}

struct Matrix {
  size_t rows = 0, cols = 0;
  std::vector<double> v;
  double at(size_t r, size_t c) const { return v[r * cols + c]; }
};

Matrix as_matrix(const Obj& a, const std::string& key, const std::string& src) {
  if (a.kind != Kind::kArray) throw input_error(src, ": \"", key, "\" is a ", kind_name(a.kind), ", not a numpy array");
  if (!a.built || !a.dtype || a.dtype->itemsize <= 0) {
    throw input_error(src, ": \"", key, "\" is an incomplete numpy array (malformed pickle)");
  }
  Matrix m;
  if (a.shape.size() == 2) {
    m.rows = a.shape[0]; m.cols = a.shape[1];
  } else if (a.shape.size() == 1) {
    m.rows = 1; m.cols = a.shape[0];
  } else if (a.shape.empty()) {
    m.rows = m.cols = 1;
  } else {
    throw input_error(src, ": \"", key, "\" has ", a.shape.size(), " dimensions (expected 1 or 2)");
  }
  m.v.resize(m.rows * m.cols);
  for (size_t r = 0; r < m.rows; ++r) {
    for (size_t c = 0; c < m.cols; ++c) {
      const size_t flat = a.fortran ? c * m.rows + r : r * m.cols + c;
      const double x = element(a, flat);
      if (!std::isfinite(x)) throw input_error(src, ": \"", key, "\"[", r, ", ", c, "] is not finite");
      m.v[r * m.cols + c] = x;
    }
  }
  return m;
}

}  // namespace

motion::MotionClip parse_aist(std::span<const std::uint8_t> bytes, const std::string& source) {
  if (bytes.empty()) throw input_error(source, ": the file is empty");
  Unpickler up(bytes, source);
  const Ref root = up.run();
  if (root->kind != Kind::kDict) throw input_error(source, ": the pickle holds a ", kind_name(root->kind), ", not a dict");
  auto find = [&](const char* key) -> const Obj& {
    for (const auto& [k, v] : root->dict) {
      if ((k->kind == Kind::kStr || k->kind == Kind::kBytes) && k->s == key) return *v;
    }
    throw input_error(source, ": missing \"", key, "\" (not an AIST++ motion file)");
  };
  const Matrix poses = as_matrix(find("smpl_poses"), "smpl_poses", source);
  const Matrix trans = as_matrix(find("smpl_trans"), "smpl_trans", source);
  const Obj& scaling_obj = find("smpl_scaling");
  double scaling = 0;
  if (scaling_obj.kind == Kind::kFloat) {
    scaling = scaling_obj.f;
  } else if (scaling_obj.kind == Kind::kScalar || scaling_obj.kind == Kind::kArray) {
    Obj tmp = scaling_obj;
    tmp.kind = Kind::kArray;
    if (scaling_obj.kind == Kind::kScalar) tmp.shape = {};
    const Matrix s = as_matrix(tmp, "smpl_scaling", source);
    if (s.v.size() != 1) throw input_error(source, ": \"smpl_scaling\" must hold one number (got ", s.v.size(), ")");
    scaling = s.v[0];
  } else {
    throw input_error(source, ": \"smpl_scaling\" is a ", kind_name(scaling_obj.kind), ", not a number");
  }
  if (!std::isfinite(scaling) || scaling <= 0) throw input_error(source, ": \"smpl_scaling\" must be positive (got ", scaling, ")");
  if (poses.cols != 72 || poses.rows == 0) {
    throw input_error(source, ": \"smpl_poses\" must have shape (N, 72) with N >= 1 (got (", poses.rows, ", ", poses.cols, "))");
  }
  if (trans.cols != 3 || trans.rows != poses.rows) {
    throw input_error(source, ": \"smpl_trans\" must have shape (", poses.rows, ", 3) (got (", trans.rows, ", ", trans.cols, "))");
  }
  motion::MotionClip clip;
  clip.fps = kAistFps;
  clip.frames.resize(poses.rows);
  for (size_t t = 0; t < poses.rows; ++t) {
    auto& f = clip.frames[t];
    // ref: ../shared/docs/SPECS.md §6.3 (mint preprocessing, smpl2bvh): trans / scaling is in metres. The root
    // translation is the pelvis position as in EDGE's FK (../shared/docs/SPECS.md §6.2); SMPL's rest J_0 offset
    // is not added (docs/FORMATS.md).
    f.root_translation_m = motion::Vec3{trans.at(t, 0), trans.at(t, 1), trans.at(t, 2)} / scaling;
    for (int j = 0; j < motion::kNumJoints; ++j) {
      f.local_rotations[j] = motion::from_axis_angle(
          motion::Vec3{poses.at(t, 3 * j), poses.at(t, 3 * j + 1), poses.at(t, 3 * j + 2)});
    }
  }
  clip.validate(source);
  return clip;
}

motion::MotionClip read_aist(const std::filesystem::path& path) {
  const auto bytes = read_file_bytes(path, 1ull << 31);
  return parse_aist(bytes, path.string());
}

}  // namespace df::io
