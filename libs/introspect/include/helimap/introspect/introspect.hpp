// helimap::introspect — every IDL type described once, at build time, from
// the IDL itself (cmake/HelimapReflect.cmake writes the member lists; the C++
// below derives each member's kind, offset, array extent and sequence element
// from the generated C type), and the generic code that uses the description:
// a sample to JSON or to readable text, and JSON or YAML to a sample.
// helimap-topic prints and parses every type with it; nothing here is written
// per type.
//
// The JSON mapping (docs/topic-tool.md): a struct is an object with its members
// in IDL order; arrays and sequences are arrays; integers are JSON numbers with
// every digit (64-bit ones too); floats are the shortest text that reads back
// to the same float or double; NaN and the infinities, which JSON has no
// number for, are the strings "NaN", "Infinity", "-Infinity"; booleans are
// true / false; strings are JSON strings.
#pragma once

#include "helimap.h"

#include <dds/dds.h>
#include <yaml-cpp/yaml.h>

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace helimap::introspect {

enum class Kind : uint8_t { kBool, kU8, kU16, kU32, kU64, kI8, kI16, kI32, kI64, kF32, kF64, kString, kStruct };

struct TypeDesc;

// One value's type: a scalar, a string (char*) or a nested struct.
struct Element {
  Kind kind = Kind::kU8;
  size_t size = 0;                 // bytes of one element in the C layout
  const TypeDesc* type = nullptr;  // kStruct only
};

struct Field {
  const char* name = "";
  size_t offset = 0;
  Element elem;
  uint32_t array = 0;     // N for `T name[N]`, 0 otherwise
  bool sequence = false;  // `sequence<T> name` (a dds_sequence_t in C)
  bool key = false;       // @key
};

struct TypeDesc {
  const char* name = "";  // IDL name, e.g. "helimap::msg::ScanBatch"
  size_t size = 0;        // sizeof the C struct
  std::vector<Field> fields;
  const dds_topic_descriptor_t* descriptor = nullptr;  // idlc's (dds_sample_free needs it)
  [[nodiscard]] const Field* find(const std::string& member) const;
};

// The IDL type name of a kind ("uint32", "float", "string", ...); the struct's name for kStruct.
std::string kindName(const Element& e);

// The descriptions of every struct of the IDL, in IDL order.
const std::vector<const TypeDesc*>& allTypes();
// The type named `name` (IDL name with or without "helimap::msg::", or the C name
// "helimap_msg_X"), or nullptr.
const TypeDesc* findType(const std::string& name);

// A bad value given for a sample: `what` names the member path (e.g.
// "samples[3].range_m: expected a float, got 'abc'").
class ValueError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The sample at `sample` (a C struct of type t) as one JSON object.
std::string toJson(const void* sample, const TypeDesc& t);
// As readable text, one member per line in YAML style (nested members
// indented); sequences longer than max_elements (0: no limit) show their first
// max_elements elements and "... (N more)".
std::string toText(const void* sample, const TypeDesc& t, size_t max_elements = 0);

// Fills `sample` (zeroed C struct of type t, e.g. from dds_alloc) from a YAML
// or JSON map: members not given stay zero (strings ""), members the type does
// not have, values of the wrong kind or out of range, arrays of the wrong
// length and NaN where an integer is wanted are refused with a ValueError
// naming the member. Sequences and strings are allocated with dds_alloc /
// dds_string_dup, so that dds_sample_free(sample, desc, DDS_FREE_CONTENTS)
// frees them; after a ValueError the sample may hold some of them: free it
// the same way.
void fromYaml(const YAML::Node& node, void* sample, const TypeDesc& t);
// parseYaml of the text (JSON is read as YAML's flow style), then fromYaml.
void fromText(const std::string& text, void* sample, const TypeDesc& t);

// `s` as a JSON string (quotes, backslashes and control characters escaped).
std::string jsonQuote(const std::string& s);

// A short outline of the type, one member per line ("  uint64 seq", "  MapBox[] leaves"),
// as `ros2 interface show` prints a message.
std::string outline(const TypeDesc& t);
// A JSON Schema (draft 2020-12 keywords only: type, properties, items, min/maxItems,
// title) of the JSON toJson writes for t; what an MCAP "jsonschema" schema holds.
std::string jsonSchema(const TypeDesc& t);
// The value of a top-level uint32 member of a sample (e.g. a topic's vehicle_id); 0 when the type
// has no such member.
uint32_t memberU32(const void* sample, const TypeDesc& t, const char* member);

// ---- the description of the generated C types ------------------------------------

template <class T>
const TypeDesc& typeOf();  // specialised for every generated struct (introspect.cpp)

#define HELIMAP_REFLECT_FIELD(S, member, key)
#define HELIMAP_REFLECT_STRUCT(S, ...) \
  template <>                          \
  const TypeDesc& typeOf<helimap_msg_##S>();
#include "helimap_reflect.inc"
#undef HELIMAP_REFLECT_STRUCT
#undef HELIMAP_REFLECT_FIELD

namespace detail {
template <class M>
constexpr bool kIsSequence = requires(M m) {
  m._buffer;
  m._length;
  m._maximum;
  m._release;
};

template <class M>
Element elementOf() {
  if constexpr (std::is_same_v<M, bool>)
    return {Kind::kBool, sizeof(M), nullptr};
  else if constexpr (std::is_same_v<M, uint8_t>)
    return {Kind::kU8, sizeof(M), nullptr};
  else if constexpr (std::is_same_v<M, uint16_t>)
    return {Kind::kU16, sizeof(M), nullptr};
  else if constexpr (std::is_same_v<M, uint32_t>)
    return {Kind::kU32, sizeof(M), nullptr};
  else if constexpr (std::is_same_v<M, uint64_t>)
    return {Kind::kU64, sizeof(M), nullptr};
  else if constexpr (std::is_same_v<M, int8_t>)
    return {Kind::kI8, sizeof(M), nullptr};
  else if constexpr (std::is_same_v<M, int16_t>)
    return {Kind::kI16, sizeof(M), nullptr};
  else if constexpr (std::is_same_v<M, int32_t>)
    return {Kind::kI32, sizeof(M), nullptr};
  else if constexpr (std::is_same_v<M, int64_t>)
    return {Kind::kI64, sizeof(M), nullptr};
  else if constexpr (std::is_same_v<M, float>)
    return {Kind::kF32, sizeof(M), nullptr};
  else if constexpr (std::is_same_v<M, double>)
    return {Kind::kF64, sizeof(M), nullptr};
  else if constexpr (std::is_same_v<M, char*>)
    return {Kind::kString, sizeof(M), nullptr};
  else if constexpr (std::is_class_v<M>)
    return {Kind::kStruct, sizeof(M), &typeOf<M>()};
  else
    static_assert(sizeof(M) == 0, "an IDL member type helimap::introspect does not know");
}

template <class M>
Field fieldOf(const char* name, size_t offset, bool key) {
  Field f;
  f.name = name;
  f.offset = offset;
  f.key = key;
  if constexpr (std::is_array_v<M>) {
    static_assert(std::rank_v<M> == 1, "multi-dimensional IDL arrays are not described");
    f.elem = elementOf<std::remove_extent_t<M>>();
    f.array = static_cast<uint32_t>(std::extent_v<M>);
  } else if constexpr (kIsSequence<M>) {
    static_assert(offsetof(M, _buffer) == offsetof(dds_sequence_t, _buffer) &&
                      offsetof(M, _length) == offsetof(dds_sequence_t, _length) && sizeof(M) == sizeof(dds_sequence_t),
                  "a generated sequence is laid out as dds_sequence_t");
    f.elem = elementOf<std::remove_pointer_t<decltype(M::_buffer)>>();
    f.sequence = true;
  } else {
    f.elem = elementOf<M>();
  }
  return f;
}
}  // namespace detail

}  // namespace helimap::introspect
