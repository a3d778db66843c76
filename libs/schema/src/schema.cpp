#include "helimap/config/schema.hpp"

#include "helimap/config/yaml_checked.hpp"

#include <sys/stat.h>

#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

namespace helimap::config {

struct Schema::Impl {
  enum class Mode { Load, Dump } mode = Mode::Load;
  std::string file;
  std::string prefix;  // "a.b." for nested keys
  YAML::Node node;     // the map at this level (Load)
  std::set<std::string> known;
  std::vector<std::function<bool(const std::string&)>> ignore_preds;
  std::shared_ptr<std::vector<std::string>> warnings = std::make_shared<std::vector<std::string>>();
  std::ostringstream* out = nullptr;  // Dump
  int indent = 0;

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw ConfigError(file + ": key '" + prefix + key + "': " + what);
  }
  std::string pad() const { return std::string(indent * 2, ' '); }
};

namespace {

std::string rangeText(Range r) {
  std::ostringstream s;
  if (std::isfinite(r.min) && std::isfinite(r.max))
    s << " in [" << r.min << ", " << r.max << "]";
  else if (std::isfinite(r.min))
    s << " >= " << r.min;
  else if (std::isfinite(r.max))
    s << " <= " << r.max;
  return s.str();
}

template <class T>
void scalar(Schema::Impl& im, const char* key, T& v, const char* doc, Range r, const char* type) {
  im.known.insert(key);
  if (im.mode == Schema::Impl::Mode::Dump) {
    *im.out << im.pad() << key << ": ";
    if constexpr (std::is_floating_point_v<T>) {
      char buf[32];  // the shortest text that reads back as the same double (0.1, not 0.10000000000000001)
      const bool whole = v == std::floor(v) && std::abs(v) < 1e15;  // 100000, not 1e+05
      const auto res = whole ? std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, 0)
                             : std::to_chars(buf, buf + sizeof buf, v);
      *im.out << std::string_view(buf, static_cast<size_t>(res.ptr - buf));
    } else {
      *im.out << YAML::Node(v);
    }
    *im.out << "  # " << doc << rangeText(r) << "\n";
    return;
  }
  const YAML::Node n = im.node[key];
  if (!n) return;  // keep the default
  if (!n.IsScalar())
    im.fail(key, std::string("expected ") + type + rangeText(r) + ", got a " +
                     (n.IsMap()        ? "map"
                      : n.IsSequence() ? "list"
                                       : "null"));
  T parsed{};
  try {
    parsed = n.as<T>();
  } catch (const YAML::Exception&) {
    im.fail(key, std::string("expected ") + type + rangeText(r) + ", got '" + n.Scalar() + "'");
  }
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(parsed)) im.fail(key, "expected a finite number, got '" + n.Scalar() + "'");
  }
  if constexpr (std::is_arithmetic_v<T>) {
    const double d = static_cast<double>(parsed);
    if (d < r.min || d > r.max) im.fail(key, std::string("expected ") + type + rangeText(r) + ", got " + n.Scalar());
  }
  v = parsed;
}

}  // namespace

Schema::Schema(std::shared_ptr<Impl> impl) : impl_(std::move(impl)) {}
Schema::~Schema() = default;

Schema& Schema::field(const char* k, double& v, const char* d, Range r) {
  scalar(*impl_, k, v, d, r, "a number");
  return *this;
}
Schema& Schema::field(const char* k, float& v, const char* d, Range r) {
  scalar(*impl_, k, v, d, r, "a number");
  return *this;
}
Schema& Schema::field(const char* k, int& v, const char* d, Range r) {
  scalar(*impl_, k, v, d, r, "an integer");
  return *this;
}
Schema& Schema::field(const char* k, int64_t& v, const char* d, Range r) {
  scalar(*impl_, k, v, d, r, "an integer");
  return *this;
}
Schema& Schema::field(const char* k, uint32_t& v, const char* d, Range r) {
  if (r.min < 0) r.min = 0;
  scalar(*impl_, k, v, d, r, "a non-negative integer");
  return *this;
}
Schema& Schema::field(const char* k, uint64_t& v, const char* d, Range r) {
  if (r.min < 0) r.min = 0;
  scalar(*impl_, k, v, d, r, "a non-negative integer");
  return *this;
}
Schema& Schema::field(const char* k, bool& v, const char* d) {
  scalar(*impl_, k, v, d, Range{}, "true or false");
  return *this;
}
Schema& Schema::field(const char* k, std::string& v, const char* d) {
  scalar(*impl_, k, v, d, Range{}, "a string");
  return *this;
}

Schema& Schema::field(const char* key, std::array<double, 3>& v, const char* doc, Range r) {
  auto& im = *impl_;
  im.known.insert(key);
  if (im.mode == Impl::Mode::Dump) {
    *im.out << im.pad() << key << ": [" << v[0] << ", " << v[1] << ", " << v[2] << "]  # " << doc << rangeText(r)
            << "\n";
    return *this;
  }
  const YAML::Node n = im.node[key];
  if (!n) return *this;
  if (!n.IsSequence() || n.size() != 3) im.fail(key, "expected a list of 3 numbers");
  std::array<double, 3> p{};
  for (size_t i = 0; i < 3; ++i) {
    try {
      p[i] = n[i].as<double>();
    } catch (const YAML::Exception&) {
      im.fail(key, "expected a list of 3 numbers, element " + std::to_string(i) + " is not one");
    }
    if (!std::isfinite(p[i]) || p[i] < r.min || p[i] > r.max)
      im.fail(key, "element " + std::to_string(i) + " out of range: expected a finite number" + rangeText(r));
  }
  v = p;
  return *this;
}

Schema& Schema::field(const char* key, std::vector<std::string>& v, const char* doc) {
  auto& im = *impl_;
  im.known.insert(key);
  if (im.mode == Impl::Mode::Dump) {
    *im.out << im.pad() << key << ": [";
    for (size_t i = 0; i < v.size(); ++i) *im.out << (i ? ", " : "") << v[i];
    *im.out << "]  # " << doc << "\n";
    return *this;
  }
  const YAML::Node n = im.node[key];
  if (!n) return *this;
  if (!n.IsSequence()) im.fail(key, "expected a list of strings");
  std::vector<std::string> p;
  for (const auto& e : n) {
    if (!e.IsScalar()) im.fail(key, "expected a list of strings");
    p.push_back(e.Scalar());
  }
  v = std::move(p);
  return *this;
}

void Schema::choiceImpl(const char* key, std::string& v, const char* doc, const std::vector<std::string>& names) {
  auto& im = *impl_;
  im.known.insert(key);
  std::string list;
  for (size_t i = 0; i < names.size(); ++i) list += (i ? " | " : "") + names[i];
  if (im.mode == Impl::Mode::Dump) {
    *im.out << im.pad() << key << ": " << v << "  # " << doc << " (" << list << ")\n";
    return;
  }
  const YAML::Node n = im.node[key];
  if (!n) return;
  if (!n.IsScalar()) im.fail(key, "expected one of " + list);
  for (const auto& name : names)
    if (n.Scalar() == name) {
      v = name;
      return;
    }
  im.fail(key, "expected one of " + list + ", got '" + n.Scalar() + "'");
}

Schema& Schema::ignore(const char* key) {
  impl_->known.insert(key);
  return *this;
}

Schema& Schema::ignoreIf(const std::function<bool(const std::string&)>& pred) {
  impl_->ignore_preds.push_back(pred);
  return *this;
}

const std::vector<std::string>& Schema::warnings() const {
  return *impl_->warnings;
}

namespace {
void checkUnknown(Schema::Impl& im) {
  if (im.mode != Schema::Impl::Mode::Load) return;
  for (const auto& kv : im.node) {
    const std::string k = kv.first.Scalar();  // parseYaml: a scalar
    if (im.known.count(k)) continue;
    bool ignored = false;
    for (const auto& p : im.ignore_preds)
      if (p(k)) ignored = true;
    if (ignored) {
      im.warnings->push_back(im.file + ": key '" + im.prefix + k + "' ignored");
      continue;
    }
    std::string expected;
    for (const auto& kk : im.known) expected += (expected.empty() ? "" : ", ") + kk;
    im.fail(k, "unknown key (expected one of: " + expected + ")");
  }
}
}  // namespace

Schema& Schema::section(const char* key, const std::function<void(Schema&)>& f) {
  auto& im = *impl_;
  im.known.insert(key);
  auto sub = std::make_shared<Impl>();
  sub->mode = im.mode;
  sub->file = im.file;
  sub->prefix = im.prefix + key + ".";
  sub->warnings = im.warnings;
  sub->out = im.out;
  sub->indent = im.indent + 1;
  if (im.mode == Impl::Mode::Dump) {
    *im.out << im.pad() << key << ":\n";
  } else {
    const YAML::Node n = im.node[key];
    if (!n) {
      sub->node = YAML::Node(YAML::NodeType::Map);
    } else if (!n.IsMap()) {
      im.fail(key, "expected a map");
    } else {
      sub->node = n;
    }
  }
  Schema s(sub);
  f(s);
  checkUnknown(*sub);
  return *this;
}

std::string readConfigText(const std::string& path, size_t max_bytes) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw ConfigError(path + ": cannot open the file: no such file");
  if (S_ISDIR(st.st_mode)) throw ConfigError(path + ": is a directory, not a file");
  if (!S_ISREG(st.st_mode)) throw ConfigError(path + ": is not a regular file (a device, a FIFO or a socket)");
  if (static_cast<uint64_t>(st.st_size) > max_bytes)
    throw ConfigError(path + ": " + std::to_string(st.st_size) + " bytes, more than a config file may have (" +
                      std::to_string(max_bytes) + ")");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot open the file");
  std::string text;
  text.resize(static_cast<size_t>(st.st_size));
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<size_t>(in.gcount()));
  if (in.bad()) throw ConfigError(path + ": cannot read the file");
  return text;
}

namespace {
void checkTree(const YAML::Node& n, const std::string& name, const std::string& at, int depth, size_t& visited) {
  if (depth > 64) throw ConfigError(name + ": key '" + at + "': nested more than 64 levels deep");
  // aliases share nodes: a few lines of &a [*b, *b, ...] can stand for billions of them
  if (++visited > 1000000) throw ConfigError(name + ": more than a million values (aliases nested too far?)");
  if (n.IsMap()) {
    std::set<std::string> seen;
    for (const auto& kv : n) {
      if (!kv.first.IsScalar())
        throw ConfigError(name + ": key '" + at + (at.empty() ? "" : ".") + "?': a key must be a plain word, not a " +
                          (kv.first.IsMap()        ? "map"
                           : kv.first.IsSequence() ? "list"
                                                   : "null"));
      const std::string k = kv.first.Scalar();
      const std::string here = at.empty() ? k : at + "." + k;
      if (!seen.insert(k).second) throw ConfigError(name + ": key '" + here + "': appears twice in the same map");
      checkTree(kv.second, name, here, depth + 1, visited);
    }
  } else if (n.IsSequence()) {
    for (size_t i = 0; i < n.size(); ++i) checkTree(n[i], name, at + "[" + std::to_string(i) + "]", depth + 1, visited);
  }
}
}  // namespace

YAML::Node parseYaml(const std::string& text, const std::string& name) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(name + ": not valid YAML: " + e.what());
  }
  size_t visited = 0;
  checkTree(root, name, "", 0, visited);
  return root;
}

YAML::Node loadYamlFile(const std::string& path) {
  return parseYaml(readConfigText(path), path);
}

namespace {
void loadNode(const YAML::Node& root, const std::string& name, const std::function<void(Schema&)>& describe,
              std::vector<std::string>* warnings) {
  auto im = std::make_shared<Schema::Impl>();
  im->file = name;
  if (!root || root.IsNull()) {
    im->node = YAML::Node(YAML::NodeType::Map);
  } else if (!root.IsMap()) {
    throw ConfigError(name + ": expected a YAML map at the top level");
  } else {
    im->node = root;
  }
  Schema s(im);
  describe(s);
  checkUnknown(*im);
  if (warnings) *warnings = *im->warnings;
}
}  // namespace

void loadFile(const std::string& path, const std::function<void(Schema&)>& describe,
              std::vector<std::string>* warnings) {
  loadString(readConfigText(path), path, describe, warnings);
}

void loadString(const std::string& text, const std::string& name, const std::function<void(Schema&)>& describe,
                std::vector<std::string>* warnings) {
  loadNode(parseYaml(text, name), name, describe, warnings);
}

void loadFileWithOverrides(const std::string& path, const std::vector<std::string>& overrides,
                           const std::function<void(Schema&)>& describe, std::vector<std::string>* warnings,
                           const std::string& section) {
  YAML::Node root(YAML::NodeType::Map);
  std::string name = path.empty() ? std::string("<defaults>") : path;
  if (!path.empty()) {
    root = parseYaml(readConfigText(path), path);
    if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
    if (!root.IsMap()) throw ConfigError(path + ": expected a YAML map at the top level");
    if (!section.empty()) {
      const YAML::Node sub = root[section];
      if (!sub || !sub.IsMap()) throw ConfigError(path + ": no section '" + section + "' (a map) in the file");
      root = YAML::Clone(sub);
    }
  }
  for (const auto& o : overrides) {
    const auto eq = o.find('=');
    if (eq == std::string::npos || eq == 0) throw ConfigError("--set '" + o + "': expected KEY=VALUE");
    const std::string key = o.substr(0, eq);
    YAML::Node value;
    try {
      value = parseYaml(o.substr(eq + 1), "--set '" + o + "'");
    } catch (const ConfigError& e) {
      throw ConfigError("--set '" + o + "': value is not valid YAML (" + e.what() + ")");
    }
    std::vector<std::string> parts;
    std::stringstream ks(key);
    for (std::string p; std::getline(ks, p, '.');) parts.push_back(p);
    std::vector<YAML::Node> chain{root};
    for (size_t i = 0; i + 1 < parts.size(); ++i) {
      YAML::Node next = chain.back()[parts[i]];
      if (!next || next.IsNull()) {
        chain.back()[parts[i]] = YAML::Node(YAML::NodeType::Map);
        next = chain.back()[parts[i]];
      }
      if (!next.IsMap()) throw ConfigError("--set '" + o + "': '" + parts[i] + "' is not a map");
      chain.push_back(next);
    }
    chain.back()[parts.back()] = value;
    name = name + " (with --set)";
  }
  loadNode(root, path.empty() ? std::string("--set") : path, describe, warnings);
}

std::string dump(const std::function<void(Schema&)>& describe) {
  std::ostringstream out;
  auto im = std::make_shared<Schema::Impl>();
  im->mode = Schema::Impl::Mode::Dump;
  im->out = &out;
  Schema s(im);
  describe(s);
  return out.str();
}

}  // namespace helimap::config
