// helimap::config — fills an Options struct from YAML with yaml-cpp, through one
// describe() function per struct.
//
// A struct's describe(Schema&, Options&) names each key once; the same function
// loads a file (unknown key, wrong type or out-of-range value -> ConfigError
// naming the file, the key path and what was expected) and prints the defaults
// (--print-config). The YAML's nesting mirrors the struct's.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace helimap::config {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Range {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
};

class Schema {
 public:
  struct Impl;
  explicit Schema(std::shared_ptr<Impl> impl);
  ~Schema();

  Schema& field(const char* key, double& v, const char* doc, Range r = {});
  Schema& field(const char* key, float& v, const char* doc, Range r = {});
  Schema& field(const char* key, int& v, const char* doc, Range r = {});
  Schema& field(const char* key, int64_t& v, const char* doc, Range r = {});
  Schema& field(const char* key, uint32_t& v, const char* doc, Range r = {});
  Schema& field(const char* key, uint64_t& v, const char* doc, Range r = {});
  Schema& field(const char* key, bool& v, const char* doc);
  Schema& field(const char* key, std::string& v, const char* doc);
  Schema& field(const char* key, std::array<double, 3>& v, const char* doc, Range r = {});
  Schema& field(const char* key, std::vector<std::string>& v, const char* doc);

  // An enum given by name: choices maps names to values.
  template <class E>
  Schema& choice(const char* key, E& v, const char* doc, std::initializer_list<std::pair<const char*, E>> choices) {
    std::vector<std::string> names;
    std::string current;
    for (auto& [n, e] : choices) {
      names.emplace_back(n);
      if (e == v) current = n;
    }
    std::string chosen = current;
    choiceImpl(key, chosen, doc, names);
    for (auto& [n, e] : choices)
      if (chosen == n) v = e;
    return *this;
  }

  // A nested map.
  Schema& section(const char* key, const std::function<void(Schema&)>& f);

  // Keys that may appear and are ignored (e.g. informational copies).
  Schema& ignore(const char* key);
  // Every key of this level is accepted when pred(key) holds (with a warning).
  Schema& ignoreIf(const std::function<bool(const std::string&)>& pred);

  [[nodiscard]] const std::vector<std::string>& warnings() const;

 private:
  void choiceImpl(const char* key, std::string& v, const char* doc, const std::vector<std::string>& names);
  std::shared_ptr<Impl> impl_;
};

// Loads `path` into `out` through describe. Throws ConfigError.
void loadFile(const std::string& path, const std::function<void(Schema&)>& describe,
              std::vector<std::string>* warnings = nullptr);
// Loads YAML text (name is used in messages).
void loadString(const std::string& text, const std::string& name, const std::function<void(Schema&)>& describe,
                std::vector<std::string>* warnings = nullptr);
// Loads `path` (empty: no file, defaults only), then applies overrides
// "a.b.key=value" (value parsed as YAML), then fills through describe.
// section: when not empty, the options are the map under that top-level key
// (one file holding several components' options, e.g. config/thesis.yaml).
void loadFileWithOverrides(const std::string& path, const std::vector<std::string>& overrides,
                           const std::function<void(Schema&)>& describe, std::vector<std::string>* warnings = nullptr,
                           const std::string& section = {});
// The text of a config file: a regular file (not a directory, a device or a
// FIFO) of at most max_bytes. Throws ConfigError naming the path.
std::string readConfigText(const std::string& path, size_t max_bytes = size_t(16) << 20);
// Renders the current values (defaults) as commented YAML.
std::string dump(const std::function<void(Schema&)>& describe);

template <class O>
O load(const std::string& path) {
  O o{};
  loadFile(path, [&](Schema& s) { describe(s, o); });
  return o;
}

}  // namespace helimap::config
