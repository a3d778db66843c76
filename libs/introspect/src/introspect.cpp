#include "helimap/introspect/introspect.hpp"

#include "helimap/config/yaml_checked.hpp"

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <string_view>

namespace helimap::introspect {

// ---- the descriptions: one specialisation per IDL struct, from the generated member lists

#define HELIMAP_REFLECT_FIELD(S, member, key) \
  detail::fieldOf<decltype(helimap_msg_##S::member)>(#member, offsetof(helimap_msg_##S, member), key),
#define HELIMAP_REFLECT_STRUCT(S, ...)                                                                     \
  template <>                                                                                              \
  const TypeDesc& typeOf<helimap_msg_##S>() {                                                              \
    static const TypeDesc d{"helimap::msg::" #S, sizeof(helimap_msg_##S), std::vector<Field>{__VA_ARGS__}, \
                            &helimap_msg_##S##_desc};                                                      \
    return d;                                                                                              \
  }
#include "helimap_reflect.inc"
#undef HELIMAP_REFLECT_STRUCT
#undef HELIMAP_REFLECT_FIELD

const std::vector<const TypeDesc*>& allTypes() {
#define HELIMAP_REFLECT_FIELD(S, member, key)
#define HELIMAP_REFLECT_STRUCT(S, ...) &typeOf<helimap_msg_##S>(),
  static const std::vector<const TypeDesc*> all{
#include "helimap_reflect.inc"
  };
#undef HELIMAP_REFLECT_STRUCT
#undef HELIMAP_REFLECT_FIELD
  return all;
}

const TypeDesc* findType(const std::string& name) {
  for (const TypeDesc* t : allTypes()) {
    const std::string full = t->name;
    const std::string shortName = full.substr(full.rfind(':') + 1);
    if (name == full || name == shortName || name == "helimap_msg_" + shortName || name == "helimap::msg::" + shortName)
      return t;
  }
  return nullptr;
}

const Field* TypeDesc::find(const std::string& member) const {
  for (const Field& f : fields)
    if (member == f.name) return &f;
  return nullptr;
}

std::string kindName(const Element& e) {
  switch (e.kind) {
    case Kind::kBool:
      return "boolean";
    case Kind::kU8:
      return "uint8";
    case Kind::kU16:
      return "uint16";
    case Kind::kU32:
      return "uint32";
    case Kind::kU64:
      return "uint64";
    case Kind::kI8:
      return "int8";
    case Kind::kI16:
      return "int16";
    case Kind::kI32:
      return "int32";
    case Kind::kI64:
      return "int64";
    case Kind::kF32:
      return "float";
    case Kind::kF64:
      return "double";
    case Kind::kString:
      return "string";
    case Kind::kStruct: {
      const std::string n = e.type->name;
      return n.substr(n.rfind(':') + 1);
    }
  }
  return "?";
}

namespace {

// ---- reading and writing one element in the C layout

const char* memberPtr(const void* sample, const Field& f) {
  return static_cast<const char*>(sample) + f.offset;
}
char* memberPtr(void* sample, const Field& f) {
  return static_cast<char*>(sample) + f.offset;
}

template <class T>
T load(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class T>
void store(char* p, T v) {
  std::memcpy(p, &v, sizeof v);
}

// JSON has no NaN or infinity: the strings "NaN", "Infinity", "-Infinity" (as
// the Protocol Buffers JSON mapping spells them); YAML has .nan, .inf, -.inf.
template <class F>
std::string shortest(F v, bool json) {
  if (std::isnan(v)) return json ? "\"NaN\"" : ".nan";
  if (std::isinf(v)) return v > 0 ? (json ? "\"Infinity\"" : ".inf") : (json ? "\"-Infinity\"" : "-.inf");
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

void appendJsonString(std::string& out, const char* s) {
  out += '"';
  for (const char* c = s ? s : ""; *c; ++c) {
    const auto u = static_cast<unsigned char>(*c);
    switch (u) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (u < 0x20) {
          char esc[8];
          std::snprintf(esc, sizeof esc, "\\u%04x", u);
          out += esc;
        } else {
          out += static_cast<char>(u);
        }
    }
  }
  out += '"';
}

void scalarText(std::string& out, const Element& e, const char* p, bool json) {
  switch (e.kind) {
    case Kind::kBool:
      out += load<bool>(p) ? "true" : "false";
      break;
    case Kind::kU8:
      out += std::to_string(load<uint8_t>(p));
      break;
    case Kind::kU16:
      out += std::to_string(load<uint16_t>(p));
      break;
    case Kind::kU32:
      out += std::to_string(load<uint32_t>(p));
      break;
    case Kind::kU64:
      out += std::to_string(load<uint64_t>(p));
      break;
    case Kind::kI8:
      out += std::to_string(load<int8_t>(p));
      break;
    case Kind::kI16:
      out += std::to_string(load<int16_t>(p));
      break;
    case Kind::kI32:
      out += std::to_string(load<int32_t>(p));
      break;
    case Kind::kI64:
      out += std::to_string(load<int64_t>(p));
      break;
    case Kind::kF32:
      out += shortest(load<float>(p), json);
      break;
    case Kind::kF64:
      out += shortest(load<double>(p), json);
      break;
    case Kind::kString:
      appendJsonString(out, load<const char*>(p));
      break;
    case Kind::kStruct:
      break;
  }
}

// The elements of a member: (first element, count).
std::pair<const char*, size_t> elements(const void* sample, const Field& f) {
  const char* p = memberPtr(sample, f);
  if (f.sequence) {
    const auto* s = reinterpret_cast<const dds_sequence_t*>(p);
    return {reinterpret_cast<const char*>(s->_buffer), s->_buffer ? s->_length : 0};
  }
  return {p, f.array ? f.array : 1};
}

void structJson(std::string& out, const void* sample, const TypeDesc& t);

void elementJson(std::string& out, const Element& e, const char* p) {
  if (e.kind == Kind::kStruct)
    structJson(out, p, *e.type);
  else
    scalarText(out, e, p, true);
}

void structJson(std::string& out, const void* sample, const TypeDesc& t) {
  out += '{';
  bool first = true;
  for (const Field& f : t.fields) {
    if (!first) out += ',';
    first = false;
    appendJsonString(out, f.name);
    out += ':';
    const auto [p, n] = elements(sample, f);
    if (f.sequence || f.array) {
      out += '[';
      for (size_t i = 0; i < n; ++i) {
        if (i) out += ',';
        elementJson(out, f.elem, p + i * f.elem.size);
      }
      out += ']';
    } else {
      elementJson(out, f.elem, p);
    }
  }
  out += '}';
}

void structText(std::string& out, const void* sample, const TypeDesc& t, size_t indent, size_t max_elements,
                bool first_inline);

void fieldText(std::string& out, const Field& f, const void* sample, size_t indent, size_t max_elements) {
  const auto [p, n] = elements(sample, f);
  const size_t shown = (f.sequence && max_elements > 0 && n > max_elements) ? max_elements : n;
  if (!f.sequence && !f.array) {
    if (f.elem.kind == Kind::kStruct) {
      out += ":\n";
      structText(out, p, *f.elem.type, indent + 2, max_elements, false);
    } else {
      out += ": ";
      scalarText(out, f.elem, p, false);
      out += '\n';
    }
    return;
  }
  if (f.elem.kind != Kind::kStruct) {
    out += ": [";
    for (size_t i = 0; i < shown; ++i) {
      if (i) out += ", ";
      scalarText(out, f.elem, p + i * f.elem.size, false);
    }
    if (shown < n) out += (shown ? ", " : "") + std::string("... (") + std::to_string(n - shown) + " more)";
    out += "]\n";
    return;
  }
  if (n == 0) {
    out += ": []\n";
    return;
  }
  out += ":\n";
  for (size_t i = 0; i < shown; ++i) {
    out.append(indent + 2, ' ');
    out += "- ";
    structText(out, p + i * f.elem.size, *f.elem.type, indent + 4, max_elements, true);
  }
  if (shown < n) {
    out.append(indent + 2, ' ');
    out += "# ... (" + std::to_string(n - shown) + " more)\n";
  }
}

void structText(std::string& out, const void* sample, const TypeDesc& t, size_t indent, size_t max_elements,
                bool first_inline) {
  bool first = true;
  for (const Field& f : t.fields) {
    if (!(first && first_inline)) out.append(indent, ' ');
    first = false;
    out += f.name;
    fieldText(out, f, sample, indent, max_elements);
  }
}

// ---- parsing

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw ValueError(path.empty() ? what : path + ": " + what);
}

std::string shown(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list";
  if (n.IsMap()) return "a map";
  return "nothing";
}

template <class I>
I parseInt(const YAML::Node& n, const std::string& path, const Element& e) {
  if (!n.IsScalar()) fail(path, "expected " + kindName(e) + ", got " + shown(n));
  const std::string& s = n.Scalar();
  I v{};
  const char* b = s.data();
  const char* end = s.data() + s.size();
  if (b != end && *b == '+' && b + 1 != end && b[1] != '-') ++b;
  const auto r = std::from_chars(b, end, v);
  if (r.ec == std::errc::result_out_of_range)
    fail(path, "'" + s + "' is out of range for " + kindName(e) + " [" + std::to_string(std::numeric_limits<I>::min()) +
                   ", " + std::to_string(std::numeric_limits<I>::max()) + "]");
  if (r.ec != std::errc() || r.ptr != end || b == end) fail(path, "expected " + kindName(e) + ", got '" + s + "'");
  return v;
}

// float from decimal text directly (strtof: no double rounding); a finite
// text that overflows the kind is refused.
template <class F>
F parseFloat(const YAML::Node& n, const std::string& path, const Element& e) {
  if (!n.IsScalar()) fail(path, "expected " + kindName(e) + ", got " + shown(n));
  std::string s = n.Scalar();
  // YAML's own spellings of the special values, and JSON's strings for them
  if (s == ".nan" || s == ".NaN" || s == ".NAN") s = "nan";
  if (s == ".inf" || s == ".Inf" || s == ".INF" || s == "+.inf" || s == "+.Inf" || s == "+.INF") s = "inf";
  if (s == "-.inf" || s == "-.Inf" || s == "-.INF") s = "-inf";
  if (s.empty() || std::isspace(static_cast<unsigned char>(s.front())))
    fail(path, "expected " + kindName(e) + ", got '" + n.Scalar() + "'");
  char* end = nullptr;
  F v;
  if constexpr (std::is_same_v<F, float>)
    v = std::strtof(s.c_str(), &end);
  else
    v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size()) fail(path, "expected " + kindName(e) + ", got '" + n.Scalar() + "'");
  const bool says_inf = s.find_first_of("iI") != std::string::npos;
  if (std::isinf(v) && !says_inf) fail(path, "'" + n.Scalar() + "' is out of range for " + kindName(e));
  return v;
}

void parseElement(const YAML::Node& n, char* p, const Element& e, const std::string& path);

void parseStruct(const YAML::Node& n, char* sample, const TypeDesc& t, const std::string& path) {
  const std::string tn = kindName({Kind::kStruct, 0, &t});
  if (!n.IsMap()) fail(path, "expected a map of " + tn + "'s members, got " + shown(n));
  for (const auto& kv : n) {
    const std::string key = kv.first.Scalar();
    const Field* f = t.find(key);
    const std::string fp = path.empty() ? key : path + "." + key;
    if (f == nullptr) {
      std::string names;
      for (const Field& g : t.fields) names += std::string(names.empty() ? "" : ", ") + g.name;
      fail(fp, tn + " has no member '" + key + "' (members: " + names + ")");
    }
    const YAML::Node& v = kv.second;
    if (v.IsNull()) continue;  // not given: stays at its default
    char* p = memberPtr(sample, *f);
    if (f->array || f->sequence) {
      if (!v.IsSequence()) fail(fp, "expected a list of " + kindName(f->elem) + ", got " + shown(v));
      const size_t n_el = v.size();
      if (f->array && n_el != f->array)
        fail(fp, "expected " + std::to_string(f->array) + " elements, got " + std::to_string(n_el));
      char* first = p;
      if (f->sequence) {
        if (n_el > std::numeric_limits<uint32_t>::max()) fail(fp, "too many elements");
        auto* s = reinterpret_cast<dds_sequence_t*>(p);
        s->_buffer = n_el ? static_cast<uint8_t*>(dds_alloc(n_el * f->elem.size)) : nullptr;
        s->_length = s->_maximum = static_cast<uint32_t>(n_el);
        s->_release = true;
        first = reinterpret_cast<char*>(s->_buffer);
      }
      for (size_t i = 0; i < n_el; ++i)
        parseElement(v[i], first + i * f->elem.size, f->elem, fp + "[" + std::to_string(i) + "]");
    } else {
      parseElement(v, p, f->elem, fp);
    }
  }
}

void parseElement(const YAML::Node& n, char* p, const Element& e, const std::string& path) {
  switch (e.kind) {
    case Kind::kBool: {
      if (!n.IsScalar()) fail(path, "expected boolean, got " + shown(n));
      const std::string& s = n.Scalar();
      if (s == "true" || s == "True" || s == "TRUE")
        store<bool>(p, true);
      else if (s == "false" || s == "False" || s == "FALSE")
        store<bool>(p, false);
      else
        fail(path, "expected boolean (true or false), got '" + s + "'");
      return;
    }
    case Kind::kU8:
      store(p, parseInt<uint8_t>(n, path, e));
      return;
    case Kind::kU16:
      store(p, parseInt<uint16_t>(n, path, e));
      return;
    case Kind::kU32:
      store(p, parseInt<uint32_t>(n, path, e));
      return;
    case Kind::kU64:
      store(p, parseInt<uint64_t>(n, path, e));
      return;
    case Kind::kI8:
      store(p, parseInt<int8_t>(n, path, e));
      return;
    case Kind::kI16:
      store(p, parseInt<int16_t>(n, path, e));
      return;
    case Kind::kI32:
      store(p, parseInt<int32_t>(n, path, e));
      return;
    case Kind::kI64:
      store(p, parseInt<int64_t>(n, path, e));
      return;
    case Kind::kF32:
      store(p, parseFloat<float>(n, path, e));
      return;
    case Kind::kF64:
      store(p, parseFloat<double>(n, path, e));
      return;
    case Kind::kString: {
      if (!n.IsScalar()) fail(path, "expected string, got " + shown(n));
      if (n.Scalar().find('\0') != std::string::npos) fail(path, "a string holds a NUL byte");
      char* old = load<char*>(p);
      if (old) dds_string_free(old);
      store<char*>(p, dds_string_dup(n.Scalar().c_str()));
      return;
    }
    case Kind::kStruct:
      parseStruct(n, p, *e.type, path);
      return;
  }
}

// Strings not given become "" (a null char* is not a string for every DDS peer).
void fillStrings(char* sample, const TypeDesc& t) {
  for (const Field& f : t.fields) {
    if (f.elem.kind != Kind::kString && f.elem.kind != Kind::kStruct) continue;
    char* p = memberPtr(sample, f);
    size_t n = f.array ? f.array : 1;
    if (f.sequence) {
      auto* s = reinterpret_cast<dds_sequence_t*>(p);
      p = reinterpret_cast<char*>(s->_buffer);
      n = s->_buffer ? s->_length : 0;
    }
    for (size_t i = 0; i < n; ++i) {
      char* e = p + i * f.elem.size;
      if (f.elem.kind == Kind::kStruct)
        fillStrings(e, *f.elem.type);
      else if (load<char*>(e) == nullptr)
        store<char*>(e, dds_string_dup(""));
    }
  }
}

void outlineOf(std::string& out, const TypeDesc& t, size_t indent) {
  for (const Field& f : t.fields) {
    out.append(indent, ' ');
    out += kindName(f.elem);
    if (f.array) out += "[" + std::to_string(f.array) + "]";
    if (f.sequence) out += "[]";
    out += " ";
    out += f.name;
    if (f.key) out += "  (key)";
    out += '\n';
    if (f.elem.kind == Kind::kStruct) outlineOf(out, *f.elem.type, indent + 2);
  }
}

}  // namespace

std::string toJson(const void* sample, const TypeDesc& t) {
  std::string out;
  structJson(out, sample, t);
  return out;
}

std::string toText(const void* sample, const TypeDesc& t, size_t max_elements) {
  std::string out;
  structText(out, sample, t, 0, max_elements, false);
  return out;
}

void fromYaml(const YAML::Node& node, void* sample, const TypeDesc& t) {
  parseStruct(node, static_cast<char*>(sample), t, "");
  fillStrings(static_cast<char*>(sample), t);
}

void fromText(const std::string& text, void* sample, const TypeDesc& t) {
  YAML::Node n;
  try {
    n = config::parseYaml(text, "the sample");
  } catch (const std::exception& e) {
    throw ValueError(e.what());
  }
  fromYaml(n, sample, t);
}

std::string jsonQuote(const std::string& s) {
  std::string out;
  appendJsonString(out, s.c_str());
  return out;
}

namespace {
void elementSchema(std::string& out, const Element& e) {
  switch (e.kind) {
    case Kind::kBool:
      out += R"({"type":"boolean"})";
      break;
    case Kind::kF32:
    case Kind::kF64:
      // NaN and the infinities are the strings "NaN", "Infinity", "-Infinity"
      out += R"({"type":["number","string"]})";
      break;
    case Kind::kString:
      out += R"({"type":"string"})";
      break;
    case Kind::kStruct:
      out += jsonSchema(*e.type);
      break;
    default:
      out += R"({"type":"integer"})";
      break;
  }
}
}  // namespace

std::string jsonSchema(const TypeDesc& t) {
  std::string out = R"({"type":"object","title":)" + jsonQuote(t.name) + R"(,"properties":{)";
  bool first = true;
  for (const auto& f : t.fields) {
    if (!first) out += ',';
    first = false;
    out += jsonQuote(f.name) + ':';
    if (f.array || f.sequence) {
      out += R"({"type":"array","items":)";
      elementSchema(out, f.elem);
      if (f.array) out += R"(,"minItems":)" + std::to_string(f.array) + R"(,"maxItems":)" + std::to_string(f.array);
      out += '}';
    } else {
      elementSchema(out, f.elem);
    }
  }
  return out + "}}";
}

uint32_t memberU32(const void* sample, const TypeDesc& t, const char* member) {
  const Field* f = t.find(member);
  if (f == nullptr || f->elem.kind != Kind::kU32 || f->array || f->sequence) return 0;
  uint32_t v;
  std::memcpy(&v, static_cast<const char*>(sample) + f->offset, sizeof v);
  return v;
}

std::string outline(const TypeDesc& t) {
  std::string out;
  outlineOf(out, t, 2);
  return out;
}

}  // namespace helimap::introspect
